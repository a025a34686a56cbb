"""Experiment files: one run, or a sweep of runs, described in TOML.

An experiment file has an optional top-level ``name``, an optional
``description``, a ``[run]`` table and an optional ``[sweep]`` table. Every
key of ``[run]`` defaults to the paper's setting (Hayashibe & Shimoda 2014:
the 30 % arm, eq. 4's gains, eq. 3's line, the (0, 90, 0) degree start, 70 s
at 1 ms), so a file may give only what it changes::

    name = "gains"
    [run]
    controller = "tacit"        # pd | tacit | high_gain_pd | a registered one
    load_kg = 0.5
    duration_s = 70.0

    [run.gains]
    k = 20.0
    C = 0.15

    [run.task]
    kind = "line"
    tilt_deg = 0.0

    [sweep]                     # keys are dotted paths into [run]
    "gains.k" = [10.0, 20.0, 40.0]
    "gains.C" = { linspace = [0.05, 0.3, 6] }
    load_kg = [0.0, 0.5, 1.0]

The keys of ``[run]`` (units in the names or in brackets):

``arm``
    ``"paper"`` (default: section 2.4's segments, De Leva's centres of mass),
    ``"de_leva"`` (:func:`tacitarm.de_leva_arm` from ``body_mass_kg``, default
    70, and ``n_links``, default 3) or ``"custom"`` (the default when
    ``segments`` is given).
``segments``
    For ``arm = "custom"``: a list of at least two tables ``{length_m, mass_kg,
    com_m, inertia_kg_m2, name}`` (``name`` optional), shoulder first.
``com``
    ``"de_leva"`` (default) or ``"mid"``: centres of mass of the paper's and De
    Leva's arms.
``mass_scale``
    Factor on every mass, inertia and the load (paper arm: 0.3; others: 1).
``load_kg``
    Hand load as stated, before ``mass_scale`` [kg] (default 0).
``controller``
    A registered controller kind (:func:`controller_kinds`; default ``"tacit"``).
``gains``
    ``k`` [N/m], ``A`` [N m/rad], ``B`` [N m s/rad], ``C`` [1/s] (each a number,
    or ``A``/``B``/``C`` a list with one value per joint) and ``neutral_deg``
    (the neutral posture [deg]). Defaults: the controller's (eq. 4: k 20,
    A (0, 0, 0.05), B 0.01, C 0.15, neutral (0, 90, 0); high-gain PD: k 80).
``task``
    ``kind = "line"`` (default; eq. 3): ``p1``, ``p2`` [m], ``frequency_hz``,
    ``tilt_deg`` (counterclockwise about the midpoint), ``phase_deg``; or
    ``kind = "centre_out"``: ``centre`` [m], ``radius_m``, ``n_targets``,
    ``n_trials``, ``hold_s``, ``reach_s``, ``dwell_s``, ``back_s``, ``seed``.
``field``
    A force field on the hand: ``kind = "none"`` (default), ``kind = "curl"``
    with ``b`` [N s/m], or ``kind = "matrix"`` with ``B`` (2x2) [N s/m].
``q0_deg``, ``qd0_deg_s``
    Start posture [deg] (default (0, 90, 0)) and joint velocities [deg/s] (0).
``duration_s``, ``dt_s``
    Simulated time (default 70 s; a centre-out task: all its trials) and step
    (default 0.001 s); the step must divide the task's cycle (or trial) into
    whole steps and the duration must be whole steps and at least one cycle.
``integrator``, ``engine``, ``record``, ``max_speed``
    ``"semi_implicit_euler"`` | ``"rk4"``; ``"native"`` | ``"mujoco"``;
    ``"cycles"`` (default) | ``"full"`` | ``"every:K"``; the speed [rad/s] above
    which a run stops as diverged (default 1000).

Each key of ``[sweep]`` is a dotted path into ``[run]`` (``"gains.k"``,
``load_kg``, ``"task.tilt_deg"``; an integer picks a list item:
``"gains.C.2"``, ``"segments.0.mass_kg"``). Its value is a list of values or
one of ``{ linspace = [a, b, n] }`` (n values from a to b), ``{ geomspace =
[a, b, n] }`` (geometric, a and b > 0), ``{ logspace = [p, q, n] }`` (10^p to
10^q, as numpy's), ``{ range = [a, b, step] }`` (a, a + step, ... short of b,
as Python's) or ``{ values = [...] }``; generated values are rounded to 12
significant digits (so ``linspace = [0.05, 0.3, 6]`` holds exactly 0.15). The
keys combine as a grid (their Cartesian product, the last key varying
fastest). Random or Latin-hypercube samples come from a ``[sweep.sample]``
table::

    [sweep.sample]
    method = "lhs"              # or "random"
    n = 200
    seed = 1
    ranges = { "gains.k" = [5.0, 80.0], "gains.C" = [0.02, 0.6] }
    log = ["gains.k"]           # optional: uniform in log(value)

and combine with the grid keys as one more axis (every grid point takes every
sample). The runs are in grid order, samples innermost.

Every mistake raises :class:`~tacitarm.ParameterError` naming the key path
(``run.gains.C``, ``sweep."gains.k"[2]``), the value and what is allowed.
"""

from __future__ import annotations

import difflib
import functools
import hashlib
import itertools
import json
import math
import os
import re
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tacitarm._validation import ParameterError

__all__ = [
    "FIXED_OVERHEAD_S",
    "MAX_RUNS",
    "RUN_OVERHEAD_S",
    "STEP_COST_S",
    "ControllerKind",
    "Experiment",
    "build_run",
    "check_sweep",
    "controller_kinds",
    "load_experiment",
    "register_controller",
    "resolve_run",
    "trust_resolved",
]

#: The most runs one experiment may expand to.
MAX_RUNS = 1_000_000
#: Wall time of one arm step of one run on one thread [s]: native engine,
#: semi-implicit Euler, per-cycle records, 3 joints, two runs in lock step, measured
#: on the development machine (2 cores, whose speed drifts by a fifth within the
#: hour): 67-91 ns a step and thread in ``simulate_batch`` of the gain and
#: load-by-direction atlases' runs, 76 ns fitted to whole sweeps (``tacitarm sweep``
#: of ``examples/gain_atlas.toml``, 2028 runs of 70 s: 6.0-8.7 s in ``run_sweep``).
STEP_COST_S = 76e-9
#: Time per run outside the simulation loop [s]: building it, its tables, its
#: classification and the store's chunk files and consolidation; 0.14-0.20 ms measured
#: there in chunks of 128 runs and 0.18-0.29 ms in chunks of 64
#: (``benchmarks/bench_sweep.py``), more for short runs and small sweeps.
RUN_OVERHEAD_S = 0.25e-3
#: Time per sweep besides [s]: the first batch of a process loads its compiled loop
#: from the cache and the first table imports pandas (through pyarrow), then the store
#: is opened and consolidated; 0.5-0.6 s for ``examples/table1.toml`` (6 runs) there.
FIXED_OVERHEAD_S = 0.5
#: Cost of a step relative to :data:`STEP_COST_S`, by (engine, integrator), measured
#: there on 64 runs of 70 s (native) and 4 runs of 20 s (MuJoCo), 2 threads: native
#: RK4 2.9-3.0; MuJoCo (``mj_step`` from the compiled loop) 34-41 with the
#: semi-implicit Euler step and 130-140 with RK4.
COST_FACTORS = {
    ("native", "semi_implicit_euler"): 1.0,
    ("native", "rk4"): 3.0,
    ("mujoco", "semi_implicit_euler"): 35.0,
    ("mujoco", "rk4"): 130.0,
}

_MISSING = object()
_SPEC_KEYS = ("linspace", "geomspace", "logspace", "range", "values")
_MAX_JOINTS = 20
_SIG = 12  # significant digits of generated sweep values


# --- messages --------------------------------------------------------------------------------
def _fmt(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _quote(key: str) -> str:
    return key if _BARE.match(key) else json.dumps(key)


def _sweep_path(key: str, index: int | None = None) -> str:
    return f"sweep.{_quote(key)}" + ("" if index is None else f"[{index}]")


def _did_you_mean(key: str, allowed: tuple[str, ...] | list[str]) -> str:
    names = [str(a) for a in allowed]
    same = [a for a in names if a.lower() == str(key).lower()]
    close = same or difflib.get_close_matches(str(key), names, n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _unknown(where: str, data: Mapping[str, Any], allowed: tuple[str, ...], note: str = ""):
    """Raise for the first key of ``data`` not in ``allowed``."""
    for key in data:
        if key not in allowed:
            raise ParameterError(
                f"{where}.{_quote(str(key))}: unknown key{note}; allowed keys are "
                f"{sorted(allowed)}{_did_you_mean(key, allowed)}"
            )


def _table(where: str, value: Any) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ParameterError(f"{where}: must be a table, got {_fmt(value)}")
    for key in value:
        if not isinstance(key, str):
            raise ParameterError(f"{where}: keys must be strings, got {_fmt(key)}")
    return value


# --- value checks ----------------------------------------------------------------------------
def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _real(
    where: str,
    value: Any,
    unit: str = "",
    *,
    positive: bool = False,
    nonnegative: bool = False,
    maximum: float | None = None,
) -> float:
    u = f" [{unit}]" if unit else ""
    if not _is_number(value):
        raise ParameterError(f"{where}: must be a number{u}, got {_fmt(value)}")
    try:
        out = float(value)
    except OverflowError:
        raise ParameterError(f"{where}: must be a finite number{u}, got {_fmt(value)}") from None
    if not math.isfinite(out):
        raise ParameterError(f"{where}: must be a finite number{u}, got {_fmt(value)}")
    if positive and out <= 0.0:
        raise ParameterError(f"{where}: must be > 0{u}, got {_fmt(value)}")
    if nonnegative and out < 0.0:
        raise ParameterError(f"{where}: must be >= 0{u}, got {_fmt(value)}")
    if maximum is not None and out > maximum:
        raise ParameterError(f"{where}: must be <= {maximum:g}{u}, got {_fmt(value)}")
    return out


def _int(where: str, value: Any, *, minimum: int = 0, maximum: int | None = None) -> int:
    if not isinstance(value, int) or isinstance(value, bool):
        raise ParameterError(f"{where}: must be an integer, got {_fmt(value)}")
    if value < minimum or (maximum is not None and value > maximum):
        top = "" if maximum is None else f" and <= {maximum}"
        raise ParameterError(f"{where}: must be >= {minimum}{top}, got {value}")
    return int(value)


def _choice(where: str, value: Any, allowed: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in allowed:
        hint = _did_you_mean(value, allowed) if isinstance(value, str) else ""
        raise ParameterError(f"{where}: must be one of {list(allowed)}, got {_fmt(value)}{hint}")
    return value


def _vector(
    where: str, value: Any, n: int, unit: str = "", *, nonnegative: bool = False
) -> list[float]:
    if not isinstance(value, list) or len(value) != n:
        raise ParameterError(
            f"{where}: must be a list of {n} numbers{f' [{unit}]' if unit else ''}, "
            f"got {_fmt(value)}"
        )
    return [_real(f"{where}[{i}]", x, unit, nonnegative=nonnegative) for i, x in enumerate(value)]


def _gain(where: str, value: Any, n: int, unit: str) -> float | list[float]:
    """A diagonal gain: a number (every joint) or one value per joint, >= 0."""
    if isinstance(value, list):
        return _vector(where, value, n, unit, nonnegative=True)
    if not _is_number(value):
        raise ParameterError(
            f"{where}: must be a number or a list of {n} numbers (one per joint) [{unit}], "
            f"got {_fmt(value)}"
        )
    return _real(where, value, unit, nonnegative=True)


def _point(where: str, value: Any) -> list[float]:
    return _vector(where, value, 2, "m")


# --- controllers -----------------------------------------------------------------------------
_GAIN_KEYS = ("k", "A", "B", "C", "neutral_deg")


@dataclass(frozen=True)
class ControllerKind:
    """A controller an experiment file may name.

    Parameters
    ----------
    name : str
        The name in ``run.controller``.
    factory : callable
        ``factory(gains: TaskSpaceGains) -> Controller``: a fresh controller.
    gains : mapping
        Default gains that differ from eq. 4's (k 20 N/m, A (0, 0, 0.05) N m/rad,
        B 0.01 N m s/rad, C 0.15 1/s), for example ``{"k": 80.0}``.
    description : str
        One line for listings.
    """

    name: str
    factory: Callable[[Any], Any]
    gains: Mapping[str, Any] = field(default_factory=dict)
    description: str = ""

    def default_gains(self, n: int) -> dict[str, Any]:
        """The resolved default gains for an arm of ``n`` joints."""
        out: dict[str, Any] = {
            "k": 20.0,
            "A": [0.0] * (n - 1) + [0.05],
            "B": 0.01,
            "C": 0.15,
            "neutral_deg": _default_posture(n),
        }
        out.update(self.gains)
        return out


_CONTROLLERS: dict[str, ControllerKind] = {}


def register_controller(
    name: str,
    factory: Callable[[Any], Any],
    *,
    gains: Mapping[str, Any] | None = None,
    description: str = "",
    replace: bool = False,
) -> ControllerKind:
    """Make ``name`` a controller kind of experiment files.

    Parameters
    ----------
    name : str
        The name in ``run.controller`` (letters, digits, ``_`` and ``-``).
    factory : callable
        ``factory(gains: TaskSpaceGains) -> Controller``; called once per run.
    gains : mapping, optional
        Its default gains where they differ from eq. 4's (keys k, A, B, C,
        neutral_deg; numbers, or lists of 3 for a per-joint gain of the paper's arm).
    description : str
        One line for listings.
    replace : bool
        Replace a registered kind of the same name (otherwise that raises).

    Returns
    -------
    ControllerKind
    """
    if not isinstance(name, str) or not _BARE.match(name):
        raise ParameterError(
            f"controller name must be letters, digits, '_' or '-', got {_fmt(name)}"
        )
    if not callable(factory):
        raise ParameterError(f"factory of controller {name!r} must be callable")
    if name in _CONTROLLERS and not replace:
        raise ParameterError(
            f"controller {name!r} is registered already; pass replace=True to replace it"
        )
    gains = dict(gains or {})
    _unknown(f"controller {name!r} gains", gains, _GAIN_KEYS)
    kind = ControllerKind(name, factory, gains, description)
    _resolve_gains(f"controller {name!r} gains", {}, kind, 3)  # checks the defaults
    _CONTROLLERS[name] = kind
    _MEMO.cache_clear()
    return kind


def controller_kinds() -> tuple[str, ...]:
    """Names of the registered controller kinds, in registration order."""
    return tuple(_CONTROLLERS)


def _register_paper_controllers() -> None:
    from tacitarm.controllers.feedback import FeedbackController, TacitLearningController

    register_controller("pd", FeedbackController, description="eq. 1: task-space PD")
    register_controller(
        "tacit", TacitLearningController, description="eq. 2: PD plus tacit learning"
    )
    register_controller(
        "high_gain_pd",
        FeedbackController,
        gains={"k": 80.0},
        description="eq. 1 with 4 k (80 N/m)",
    )


# --- the [run] table -------------------------------------------------------------------------
_ARMS = ("paper", "de_leva", "custom")
_ARM_KEYS = {
    "paper": ("com", "mass_scale", "load_kg"),
    "de_leva": ("body_mass_kg", "n_links", "com", "mass_scale", "load_kg"),
    "custom": ("segments", "mass_scale", "load_kg"),
}
_COMMON_KEYS = (
    "arm",
    "controller",
    "gains",
    "task",
    "field",
    "q0_deg",
    "qd0_deg_s",
    "duration_s",
    "dt_s",
    "integrator",
    "engine",
    "record",
    "max_speed",
)
RUN_KEYS = (
    "arm",
    "segments",
    "body_mass_kg",
    "n_links",
    "com",
    "mass_scale",
    "load_kg",
    *_COMMON_KEYS[1:],
)
_SEGMENT_KEYS = ("length_m", "mass_kg", "com_m", "inertia_kg_m2", "name")
_TASK_KEYS = {
    "line": ("kind", "p1", "p2", "frequency_hz", "tilt_deg", "phase_deg"),
    "centre_out": (
        "kind",
        "centre",
        "radius_m",
        "n_targets",
        "n_trials",
        "hold_s",
        "reach_s",
        "dwell_s",
        "back_s",
        "seed",
    ),
}
_FIELD_KEYS = {"none": ("kind",), "curl": ("kind", "b"), "matrix": ("kind", "B")}
_TABLES = ("gains", "task", "field")


def _default_posture(n: int) -> list[float]:
    """(0, 90, 0, ...) degrees: the paper's start and neutral posture, for n joints."""
    return [0.0, 90.0] + [0.0] * (n - 2) if n >= 2 else [0.0] * n


def _kind_keys(where: str, data: Mapping[str, Any], key: str, allowed: tuple[str, ...], kind):
    """Raise for keys of another kind (naming it) or unknown keys."""
    everything = tuple(dict.fromkeys(itertools.chain(*_ARM_KEYS.values(), RUN_KEYS)))
    for k in data:
        if k in allowed:
            continue
        if k in everything:
            raise ParameterError(
                f"{where}.{_quote(k)}: does not apply to {key} = {kind!r}; with {key} = "
                f"{kind!r} the keys are {sorted(allowed)}"
            )
    _unknown(where, data, allowed)


def _resolve_arm(raw: Mapping[str, Any], where: str) -> tuple[dict[str, Any], int]:
    arm = raw.get("arm", "custom" if "segments" in raw else "paper")
    arm = _choice(f"{where}.arm", arm, _ARMS)
    allowed = ("arm", *_ARM_KEYS[arm], *_COMMON_KEYS[1:])
    _kind_keys(where, raw, "arm", allowed, arm)
    out: dict[str, Any] = {"arm": arm}
    if arm == "custom":
        segs = raw.get("segments", _MISSING)
        if segs is _MISSING:
            raise ParameterError(
                f"{where}.segments: arm = 'custom' needs a list of segments, shoulder first, "
                "each a table {length_m, mass_kg, com_m, inertia_kg_m2}"
            )
        if not isinstance(segs, list) or not 2 <= len(segs) <= _MAX_JOINTS:
            raise ParameterError(
                f"{where}.segments: must be a list of 2 to {_MAX_JOINTS} tables, got {_fmt(segs)}"
            )
        out["segments"] = []
        for i, seg in enumerate(segs):
            w = f"{where}.segments[{i}]"
            seg = _table(w, seg)
            _unknown(w, seg, _SEGMENT_KEYS)
            one: dict[str, Any] = {}
            for key, unit, pos in (
                ("length_m", "m", True),
                ("mass_kg", "kg", False),
                ("com_m", "m", False),
                ("inertia_kg_m2", "kg m^2", False),
            ):
                if key not in seg:
                    raise ParameterError(f"{w}.{key}: missing; each segment needs {key} [{unit}]")
                one[key] = _real(f"{w}.{key}", seg[key], unit, positive=pos, nonnegative=True)
            name = seg.get("name", "")
            if not isinstance(name, str):
                raise ParameterError(f"{w}.name: must be a string, got {_fmt(name)}")
            one["name"] = name
            out["segments"].append(one)
        n = len(segs)
    elif arm == "de_leva":
        out["body_mass_kg"] = _real(
            f"{where}.body_mass_kg", raw.get("body_mass_kg", 70.0), "kg", positive=True
        )
        n = _int(f"{where}.n_links", raw.get("n_links", 3), minimum=2, maximum=_MAX_JOINTS)
        out["n_links"] = n
    else:
        n = 3
    if arm != "custom":
        out["com"] = _choice(f"{where}.com", raw.get("com", "de_leva"), ("de_leva", "mid"))
    out["mass_scale"] = _real(
        f"{where}.mass_scale",
        raw.get("mass_scale", 0.3 if arm == "paper" else 1.0),
        positive=True,
        maximum=1e6,
    )
    out["load_kg"] = _real(
        f"{where}.load_kg", raw.get("load_kg", 0.0), "kg", nonnegative=True, maximum=1e6
    )
    return out, n


def _resolve_gains(
    where: str, raw: Any, kind: ControllerKind, n: int
) -> dict[str, float | list[float]]:
    raw = _table(where, raw)
    _unknown(where, raw, _GAIN_KEYS)
    d = kind.default_gains(n)
    d.update(raw)
    return {
        "k": _real(f"{where}.k", d["k"], "N/m", nonnegative=True),
        "A": _gain(f"{where}.A", d["A"], n, "N m/rad"),
        "B": _gain(f"{where}.B", d["B"], n, "N m s/rad"),
        "C": _gain(f"{where}.C", d["C"], n, "1/s"),
        "neutral_deg": _vector(f"{where}.neutral_deg", d["neutral_deg"], n, "deg"),
    }


def _resolve_task(where: str, raw: Any) -> dict[str, Any]:
    raw = _table(where, raw)
    kind = _choice(f"{where}.kind", raw.get("kind", "line"), tuple(_TASK_KEYS))
    allowed = _TASK_KEYS[kind]
    for key in raw:
        if key not in allowed and any(key in keys for keys in _TASK_KEYS.values()):
            raise ParameterError(
                f"{where}.{_quote(key)}: does not apply to kind = {kind!r}; its keys are "
                f"{sorted(allowed)}"
            )
    _unknown(where, raw, allowed, f" for task kind {kind!r}")
    g = raw.get
    if kind == "line":
        out = {
            "kind": "line",
            "p1": _point(f"{where}.p1", g("p1", [0.25, -0.5])),
            "p2": _point(f"{where}.p2", g("p2", [0.35, -0.1])),
            "frequency_hz": _real(
                f"{where}.frequency_hz", g("frequency_hz", 0.5), "Hz", positive=True
            ),
            "tilt_deg": _real(f"{where}.tilt_deg", g("tilt_deg", 0.0), "deg"),
            "phase_deg": _real(f"{where}.phase_deg", g("phase_deg", 0.0), "deg"),
        }
        if out["p1"] == out["p2"]:
            raise ParameterError(f"{where}.p2: must differ from p1, both are {out['p1']}")
        return out
    out = {
        "kind": "centre_out",
        "centre": _point(f"{where}.centre", g("centre", [0.3, -0.3])),
        "radius_m": _real(f"{where}.radius_m", g("radius_m", 0.1), "m", positive=True),
        "n_targets": _int(f"{where}.n_targets", g("n_targets", 8), minimum=1, maximum=10_000),
        "n_trials": _int(f"{where}.n_trials", g("n_trials", 48), minimum=1, maximum=100_000),
    }
    for key, pos in (("hold_s", False), ("reach_s", True), ("dwell_s", False), ("back_s", True)):
        out[key] = _real(f"{where}.{key}", g(key, 0.5), "s", positive=pos, nonnegative=True)
    out["seed"] = _int(f"{where}.seed", g("seed", 0), minimum=0, maximum=2**63 - 1)
    return out


def _resolve_field(where: str, raw: Any) -> dict[str, Any]:
    raw = _table(where, raw)
    kind = _choice(f"{where}.kind", raw.get("kind", "none"), tuple(_FIELD_KEYS))
    _unknown(where, raw, _FIELD_KEYS[kind], f" for field kind {kind!r}")
    if kind == "none":
        return {"kind": "none"}
    if kind == "curl":
        if "b" not in raw:
            raise ParameterError(f"{where}.b: missing; a curl field needs b [N s/m]")
        return {"kind": "curl", "b": _real(f"{where}.b", raw["b"], "N s/m")}
    if "B" not in raw:
        raise ParameterError(f"{where}.B: missing; a matrix field needs B, 2x2 [N s/m]")
    rows = raw["B"]
    if not isinstance(rows, list) or len(rows) != 2:
        raise ParameterError(f"{where}.B: must be a 2x2 list of lists [N s/m], got {_fmt(rows)}")
    return {
        "kind": "matrix",
        "B": [_vector(f"{where}.B[{i}]", r, 2, "N s/m") for i, r in enumerate(rows)],
    }


def _task_period(task: Mapping[str, Any]) -> float:
    if task["kind"] == "line":
        return 1.0 / task["frequency_hz"]
    return task["hold_s"] + task["reach_s"] + task["dwell_s"] + task["back_s"]


def _resolve(raw: Any, where: str = "run") -> dict[str, Any]:
    raw = _table(where, raw)
    _unknown(where, raw, RUN_KEYS)
    out, n = _resolve_arm(raw, where)
    name = raw.get("controller", "tacit")
    if not isinstance(name, str) or name not in _CONTROLLERS:
        hint = _did_you_mean(name, tuple(_CONTROLLERS)) if isinstance(name, str) else ""
        raise ParameterError(
            f"{where}.controller: must be one of {list(_CONTROLLERS)} (or a kind registered "
            f"with tacitarm.sweeps.register_controller), got {_fmt(name)}{hint}"
        )
    out["controller"] = name
    out["gains"] = _resolve_gains(f"{where}.gains", raw.get("gains", {}), _CONTROLLERS[name], n)
    task = out["task"] = _resolve_task(f"{where}.task", raw.get("task", {}))
    out["field"] = _resolve_field(f"{where}.field", raw.get("field", {}))
    out["q0_deg"] = _vector(f"{where}.q0_deg", raw.get("q0_deg", _default_posture(n)), n, "deg")
    out["qd0_deg_s"] = _vector(f"{where}.qd0_deg_s", raw.get("qd0_deg_s", [0.0] * n), n, "deg/s")
    period = _task_period(task)
    default_duration = task["n_trials"] * period if task["kind"] == "centre_out" else 70.0
    duration = _real(
        f"{where}.duration_s", raw.get("duration_s", default_duration), "s", positive=True
    )
    dt = _real(f"{where}.dt_s", raw.get("dt_s", 1e-3), "s", positive=True, maximum=1.0)
    per = round(period / dt)
    if per < 2 or abs(per * dt - period) > 1e-9 * period:
        what = "cycle" if task["kind"] == "line" else "trial"
        raise ParameterError(
            f"{where}.dt_s: must divide the task's {period:g} s {what} into a whole number "
            f"(>= 2) of steps, got {dt!r} ({period / dt:.6g} steps; for example 0.001 or 0.0005)"
        )
    steps = round(duration / dt)
    if abs(steps * dt - duration) > 1e-9 * duration:
        raise ParameterError(
            f"{where}.duration_s: must be a whole number of steps of dt_s = {dt!r}, got "
            f"{duration!r} ({duration / dt:.6g} steps)"
        )
    if steps > 10**10:
        raise ParameterError(f"{where}.duration_s: at most 1e10 steps, got {steps:.3g} steps")
    if steps < per:
        raise ParameterError(
            f"{where}.duration_s: must be at least one {period:g} s cycle of the task, got "
            f"{duration!r}"
        )
    out["duration_s"] = duration
    out["dt_s"] = dt
    from tacitarm.engines import ENGINE_NAMES
    from tacitarm.simulation.batch import INTEGRATORS, parse_record

    out["integrator"] = _choice(
        f"{where}.integrator", raw.get("integrator", "semi_implicit_euler"), INTEGRATORS
    )
    out["engine"] = _choice(f"{where}.engine", raw.get("engine", "native"), ENGINE_NAMES)
    record = raw.get("record", "cycles")
    try:
        parse_record(record)
    except (ParameterError, TypeError):
        raise ParameterError(
            f"{where}.record: must be 'cycles', 'full' or 'every:K' with an integer K >= 1, "
            f"got {_fmt(record)}"
        ) from None
    out["record"] = record
    out["max_speed"] = _real(
        f"{where}.max_speed", raw.get("max_speed", 1000.0), "rad/s", positive=True
    )
    _check_objects(out, where)
    return out


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


@functools.lru_cache(maxsize=4096)
def _arm_cached(text: str):
    a = json.loads(text)
    from tacitarm.arm.anthropometry import de_leva_arm
    from tacitarm.arm.model import ArmParams, Segment
    from tacitarm.experiments.presets import paper_arm

    if a["arm"] == "paper":
        return paper_arm(a["load_kg"], com=a["com"], mass_scale=a["mass_scale"])
    if a["arm"] == "de_leva":
        return de_leva_arm(
            a["body_mass_kg"],
            n_links=a["n_links"],
            com=a["com"],
            mass_scale=a["mass_scale"],
            load_mass=a["load_kg"],
        )
    segs = tuple(
        Segment(s["length_m"], s["mass_kg"], s["com_m"], s["inertia_kg_m2"], s["name"])
        for s in a["segments"]
    )
    return ArmParams(segs, load_mass=a["load_kg"]).scaled(a["mass_scale"])


def _arm_part(spec: Mapping[str, Any]) -> str:
    keys = ("arm", "segments", "body_mass_kg", "n_links", "com", "mass_scale", "load_kg")
    return _canonical({k: spec[k] for k in keys if k in spec})


@functools.lru_cache(maxsize=4096)
def _task_cached(text: str):
    t = json.loads(text)
    from tacitarm.tasks import CentreOutTask, LineTask

    if t["kind"] == "line":
        return LineTask(
            p1=tuple(t["p1"]),
            p2=tuple(t["p2"]),
            frequency=t["frequency_hz"],
            tilt=math.radians(t["tilt_deg"]),
            phase=math.radians(t["phase_deg"]),
            name=f"line tilted {t['tilt_deg']:g} deg",
        )
    return CentreOutTask(
        centre=tuple(t["centre"]),
        radius=t["radius_m"],
        n_targets=t["n_targets"],
        n_trials=t["n_trials"],
        hold=t["hold_s"],
        reach=t["reach_s"],
        dwell=t["dwell_s"],
        back=t["back_s"],
        seed=t["seed"],
    )


def _gains_object(spec: Mapping[str, Any]):
    from tacitarm.controllers.feedback import TaskSpaceGains

    g = spec["gains"]
    return TaskSpaceGains(
        neutral=tuple(math.radians(x) for x in g["neutral_deg"]),
        k=g["k"],
        A=g["A"],
        B=g["B"],
        C=g["C"],
    )


def _field_object(spec: Mapping[str, Any]):
    from tacitarm.engines.fields import VelocityField

    f = spec["field"]
    if f["kind"] == "none":
        return None
    if f["kind"] == "curl":
        return VelocityField.curl(f["b"])
    return VelocityField(tuple(tuple(r) for r in f["B"]))


def _check_objects(spec: Mapping[str, Any], where: str) -> None:
    """Build the arm, task, gains and field once: their own checks, prefixed by the path."""
    for part, make in (
        ("arm", lambda: _arm_cached(_arm_part(spec))),
        ("task", lambda: _task_cached(_canonical(spec["task"]))),
        ("gains", lambda: _gains_object(spec)),
        ("field", lambda: _field_object(spec)),
    ):
        try:
            make()
        except (ParameterError, TypeError, ValueError, OverflowError) as exc:
            raise ParameterError(f"{where} ({part}): {exc}") from None


def _dump(obj: Any) -> str:
    return json.dumps(obj, separators=(",", ":"), allow_nan=False)


class _Memo:
    """A bounded, thread-safe memo of resolved run tables (least recently used dropped).

    Maps the canonical text of a run table to the resolved table's text. A
    resolved table resolves to itself, so each result is also entered under
    its own canonical text: building a run from a resolved spec (as every
    sweep does, on every worker) skips the checks it has passed already.
    """

    def __init__(self, size: int) -> None:
        import collections
        import threading

        self.size = size
        self.data: collections.OrderedDict[tuple[str, str], str] = collections.OrderedDict()
        self.lock = threading.Lock()

    def get(self, key: tuple[str, str]) -> str | None:
        with self.lock:
            out = self.data.get(key)
            if out is not None:
                self.data.move_to_end(key)
            return out

    def put(self, key: tuple[str, str], value: str) -> None:
        with self.lock:
            self.data[key] = value
            self.data.move_to_end(key)
            while len(self.data) > self.size:
                self.data.popitem(last=False)

    def cache_clear(self) -> None:
        with self.lock:
            self.data.clear()


_MEMO = _Memo(65536)


def _resolve_cached(text: str, where: str) -> str:
    hit = _MEMO.get((text, where)) or _MEMO.get((text, ""))
    if hit is not None:
        return hit
    out = _resolve(json.loads(text), where)
    dumped = _dump(out)
    _MEMO.put((text, where), dumped)
    _MEMO.put((_canonical(out), ""), dumped)  # a fixed point, whatever the key path
    return dumped


def trust_resolved(tables: Sequence[Mapping[str, Any]]) -> None:
    """Enter run tables resolved by this package version elsewhere as already checked.

    A sweep's client resolves every run table (:meth:`Experiment.specs`) and
    sends them to Dask workers, whose memo is empty: without this, each
    worker would check each table again (about 0.1 ms a run). Only the memo of
    :func:`resolve_run` is filled (each table maps to itself, as resolving a
    resolved table does); the arm, task, gains and field objects still check
    their own values when :func:`build_run` makes them. A table that is not a
    resolved one must not be passed: it would be taken as it is.

    Parameters
    ----------
    tables : sequence of mapping
        Resolved run tables (``Experiment.specs()``), as the client sent them.
    """
    for table in tables:
        text = _canonical(table)
        if _MEMO.get((text, "")) is None:
            _MEMO.put((text, ""), _dump(table))


def resolve_run(table: Mapping[str, Any], where: str = "run") -> dict[str, Any]:
    """The run table ``table`` with every default filled in and every value checked.

    Parameters
    ----------
    table : mapping
        A ``[run]`` table (as ``tomllib`` reads it); resolving a resolved table
        gives it back unchanged.
    where : str
        The key path that error messages start with.

    Returns
    -------
    dict
        Plain JSON-ready values, keys in a fixed order.

    Raises
    ------
    ParameterError
        Naming the key path, the value and what is allowed.
    """
    try:
        text = _canonical(table)
    except (TypeError, ValueError):
        return _resolve(table, where)  # not JSON-ready: the checks name what is wrong
    return json.loads(_resolve_cached(text, where), object_pairs_hook=dict)


def check_sweep(specs: Sequence[Mapping[str, Any]]) -> None:
    """Refuse run tables that a sweep would not run as they ask.

    A sweep stores per-cycle tables (``runs.parquet``, ``cycles.parquet``):
    its runs are simulated with ``record = "cycles"``, so a file asking for
    another record is refused, not run with a record it did not ask for.

    Parameters
    ----------
    specs : sequence of mapping
        The resolved run tables (:meth:`Experiment.specs`).

    Raises
    ------
    ParameterError
        Naming ``run.record``, its value and what is allowed.
    """
    for spec in specs:
        record = spec.get("record", "cycles")
        if record != "cycles":
            raise ParameterError(
                f"run.record: a sweep stores per-cycle tables and runs with record = "
                f'"cycles", got {_fmt(record)}; leave record out of a sweep\'s file, or take '
                "the [sweep] table out and run one run with 'tacitarm run FILE.toml --save "
                "FILE.npz', which keeps the record asked for"
            )


# --- building a Run ------------------------------------------------------------------------
def build_run(spec: Mapping[str, Any], *, resolved: bool = False):
    """A :class:`tacitarm.Run` from one run table (for example one of :meth:`Experiment.specs`).

    Parameters
    ----------
    spec : mapping
        A run table; missing keys take their defaults (:func:`resolve_run`).
    resolved : bool
        ``spec`` is a table resolved by this package version (one of
        :meth:`Experiment.specs`, as a sweep passes them): it is used as it
        is, without :func:`resolve_run`. The arm, task, gains and field
        objects still check their own values.

    Returns
    -------
    tacitarm.Run
        With a fresh controller of its own; ``meta`` holds ``controller_name``.
        ``spec["record"]`` is not part of a Run: pass it to ``simulate_batch``.
    """
    from tacitarm.simulation.batch import Run

    s = spec if resolved else resolve_run(spec)
    controller = _CONTROLLERS[s["controller"]].factory(_gains_object(s))
    return Run(
        arm=_arm_cached(_arm_part(s)),
        controller=controller,
        task=_task_cached(_canonical(s["task"])),
        q0=tuple(math.radians(x) for x in s["q0_deg"]),
        duration=s["duration_s"],
        qd0=tuple(math.radians(x) for x in s["qd0_deg_s"]),
        dt=s["dt_s"],
        integrator=s["integrator"],
        engine=s["engine"],
        field=_field_object(s),
        max_speed=s["max_speed"],
        meta={"controller_name": s["controller"]},
    )


# --- the [sweep] table ---------------------------------------------------------------------
def _round(x: float) -> float:
    return float(f"{x:.{_SIG}g}")


def _triple(where: str, spec: Any, what: str) -> tuple[float, float, Any]:
    if not isinstance(spec, list) or len(spec) != 3:
        raise ParameterError(f"{where}: {what}, got {_fmt(spec)}")
    a = _real(f"{where}[0]", spec[0])
    b = _real(f"{where}[1]", spec[1])
    return a, b, spec[2]


def _count(where: str, n: Any) -> int:
    return _int(where, n, minimum=1, maximum=MAX_RUNS)


def _expand_values(where: str, value: Any) -> list[Any]:
    """The list of values of one sweep key."""
    if isinstance(value, list):
        if not value:
            raise ParameterError(f"{where}: the list of values is empty; give at least one")
        if len(value) > MAX_RUNS:
            raise ParameterError(f"{where}: at most {MAX_RUNS} values, got {len(value)}")
        return list(value)
    if not isinstance(value, Mapping):
        raise ParameterError(
            f"{where}: must be a list of values or a table with one of {list(_SPEC_KEYS)}, "
            f"got {_fmt(value)}"
        )
    keys = list(value)
    if len(keys) != 1 or keys[0] not in _SPEC_KEYS:
        raise ParameterError(
            f"{where}: a table of values must hold exactly one of {list(_SPEC_KEYS)}, got keys "
            f"{keys}" + (_did_you_mean(keys[0], _SPEC_KEYS) if len(keys) == 1 else "")
        )
    how = keys[0]
    spec = value[how]
    w = f"{where}.{how}"
    if how == "values":
        return _expand_values(w, spec)
    if how in ("linspace", "geomspace", "logspace"):
        a, b, n = _triple(w, spec, f"must be [start, stop, n] ({how})")
        n = _count(f"{w}[2]", n)
        if how == "linspace":
            out = np.linspace(a, b, n)
        elif how == "geomspace":
            if a <= 0.0 or b <= 0.0:
                raise ParameterError(f"{w}: start and stop must be > 0, got {_fmt(spec)}")
            out = np.geomspace(a, b, n)
        else:
            if max(abs(a), abs(b)) > 300.0:
                raise ParameterError(
                    f"{w}: the exponents (10^start to 10^stop) must lie in [-300, 300], "
                    f"got {_fmt(spec)}"
                )
            out = np.logspace(a, b, n)
        if n == 1:
            out = np.array([a if how != "logspace" else 10.0**a])
        return [_round(float(x)) for x in out]
    a, b, step = _triple(w, spec, "must be [start, stop, step] (range, stop left out)")
    step = _real(f"{w}[2]", step)
    if step == 0.0:
        raise ParameterError(f"{w}[2]: the step must not be 0, got {_fmt(spec[2])}")
    span = (b - a) / step
    if not math.isfinite(span) or span > MAX_RUNS:
        raise ParameterError(f"{w}: at most {MAX_RUNS} values, got {_fmt(spec)}")
    n = math.ceil(span - 1e-9)
    if n < 1:
        raise ParameterError(
            f"{w}: [start, stop, step] = {_fmt(spec)} holds no value (stop is left out; a "
            "step must go from start towards stop)"
        )
    ints = all(isinstance(x, int) and not isinstance(x, bool) for x in spec)
    if ints:
        return [int(spec[0]) + i * int(spec[2]) for i in range(n)]
    return [_round(a + i * step) for i in range(n)]


def _flatten_sweep(table: Mapping[str, Any], prefix: str, out: dict[str, Any], where: str):
    for key, value in table.items():
        if not isinstance(key, str):
            raise ParameterError(f"{where}: keys must be strings, got {_fmt(key)}")
        if not prefix and key == "sample":
            continue
        path = f"{prefix}.{key}" if prefix else key
        if isinstance(value, Mapping) and not (set(value) & set(_SPEC_KEYS)):
            if not all(isinstance(k, str) and _INDEX.match(k) for k in value):
                try:  # a key that holds a value: the table must be a table of values
                    _check_path(path, _sweep_path(path))
                except ParameterError:
                    pass
                else:
                    out[path] = value
                    continue
            if not value:
                raise ParameterError(f"{_sweep_path(path)}: an empty table sweeps nothing")
            _flatten_sweep(value, path, out, where)
            continue
        if path in out:
            raise ParameterError(f"{_sweep_path(path)}: the key is given twice")
        out[path] = value


_INDEX = re.compile(r"^(0|[1-9][0-9]*)$")


def _check_path(path: str, where: str) -> list[str | int]:
    """Split a dotted path into [run] and check that it leads to a key that can be swept."""
    parts = path.split(".")
    if any(not p for p in parts):
        raise ParameterError(f"{where}: {path!r} is not a dotted path (an empty part)")
    out: list[str | int] = []
    head = parts[0]
    if head not in RUN_KEYS:
        raise ParameterError(
            f"{where}: {head!r} is not a key of [run]; the keys are {sorted(RUN_KEYS)}"
            f"{_did_you_mean(head, RUN_KEYS)}"
        )
    if head == "record":
        raise ParameterError(f"{where}: record cannot be swept (one record for a whole sweep)")
    out.append(head)
    rest = parts[1:]
    sub: dict[str, tuple[str, ...]] = {
        "gains": _GAIN_KEYS,
        "task": tuple(dict.fromkeys(itertools.chain(*_TASK_KEYS.values()))),
        "field": tuple(dict.fromkeys(itertools.chain(*_FIELD_KEYS.values()))),
    }
    if head in sub:
        if not rest:
            raise ParameterError(
                f"{where}: run.{head} is a table; sweep its keys (for example "
                f'"{head}.{sub[head][1] if head != "gains" else "k"}")'
            )
        key = rest.pop(0)
        if key not in sub[head]:
            raise ParameterError(
                f"{where}: {key!r} is not a key of run.{head}; its keys are "
                f"{sorted(sub[head])}{_did_you_mean(key, sub[head])}"
            )
        out.append(key)
    elif head == "segments":
        if len(rest) != 2 or not _INDEX.match(rest[0]) or rest[1] not in _SEGMENT_KEYS:
            raise ParameterError(
                f"{where}: a segment's key is swept as 'segments.<index>.<key>' with <key> of "
                f"{list(_SEGMENT_KEYS)}, got {path!r}"
            )
        return [head, int(rest[0]), rest[1]]
    if rest:
        if len(rest) == 1 and _INDEX.match(rest[0]):
            out.append(int(rest[0]))
        elif len(out) == 2 and out[:2] == ["field", "B"] and len(rest) == 2:
            if not all(_INDEX.match(r) for r in rest):
                raise ParameterError(f"{where}: {path!r}: field.B is indexed by two integers")
            out.extend(int(r) for r in rest)
        else:
            raise ParameterError(
                f"{where}: {path!r} leads into nothing: {'.'.join(map(str, out))} holds a value, "
                "not a table (a list item is picked by an integer, as in 'q0_deg.1')"
            )
    return out


def _set(table: dict[str, Any], parts: list[str | int], value: Any, where: str) -> None:
    """Set ``value`` at ``parts`` in ``table`` (a resolved run table for indexed paths)."""
    dotted = "run"
    node: Any = table

    def index(p: int) -> None:
        if not isinstance(node, list) or p >= len(node):
            size = len(node) if isinstance(node, list) else 0
            raise ParameterError(
                f"{where}: {dotted}.{p}: index {p} is out of range; the list has {size} items"
            )

    for i, p in enumerate(parts[:-1]):
        nxt = parts[i + 1]
        if isinstance(p, int):
            index(p)
            child = node[p]
            child = (
                dict(child)
                if isinstance(child, dict)
                else list(child)
                if isinstance(child, list)
                else child
            )
        else:
            if not isinstance(node, dict):
                raise ParameterError(f"{where}: {dotted} is not a table")
            child = node.get(p, _MISSING)
            if isinstance(nxt, int):
                if child is _MISSING:
                    raise ParameterError(f"{where}: {dotted}.{p} is not part of this run")
                if isinstance(child, list):
                    child = [
                        dict(c) if isinstance(c, dict) else list(c) if isinstance(c, list) else c
                        for c in child
                    ]
                elif _is_number(child):  # a scalar gain: one per joint
                    child = [child] * len(table.get("q0_deg", []))
                else:
                    raise ParameterError(f"{where}: {dotted}.{p} is not a list")
            elif child is _MISSING:
                child = {}
            elif isinstance(child, dict):
                child = dict(child)
            else:
                raise ParameterError(f"{where}: {dotted}.{p} holds a value, not a table")
        node[p] = child
        node = child
        dotted = f"{dotted}.{p}"
    last = parts[-1]
    if isinstance(last, int):
        index(last)
    elif not isinstance(node, dict):
        raise ParameterError(f"{where}: {dotted} is not a table")
    node[last] = value


def _apply(
    raw: Mapping[str, Any], changes: list[tuple[list[str | int], Any]], where: str
) -> dict[str, Any]:
    """The run table ``raw`` with ``changes`` applied and resolved."""
    table = json.loads(_canonical(raw))
    plain = [(p, x) for p, x in changes if not any(isinstance(q, int) for q in p)]
    indexed = [(p, x) for p, x in changes if any(isinstance(q, int) for q in p)]
    for parts, value in plain:
        _set(table, parts, value, where)
    out = resolve_run(table, where)
    if indexed:
        for parts, value in indexed:
            _set(out, parts, value, where)
        out = resolve_run(out, where)
    return out


def _parse_sample(raw: Any) -> dict[str, Any]:
    where = "sweep.sample"
    raw = _table(where, raw)
    _unknown(where, raw, ("method", "n", "seed", "ranges", "log"))
    method = _choice(f"{where}.method", raw.get("method", "lhs"), ("lhs", "random"))
    if "n" not in raw:
        raise ParameterError(f"{where}.n: missing; give the number of samples, >= 1")
    n = _count(f"{where}.n", raw["n"])
    seed = _int(f"{where}.seed", raw.get("seed", 0), minimum=0, maximum=2**63 - 1)
    ranges_raw = raw.get("ranges", _MISSING)
    if ranges_raw is _MISSING:
        raise ParameterError(
            f"{where}.ranges: missing; give a table of [low, high] per key, e.g. "
            '{ "gains.C" = [0.05, 0.3] }'
        )
    flat: dict[str, Any] = {}
    _flatten_ranges(_table(f"{where}.ranges", ranges_raw), "", flat)
    if not flat:
        raise ParameterError(f"{where}.ranges: is empty; give at least one key")
    ranges: dict[str, list[float]] = {}
    for key, lohi in flat.items():
        w = f"{where}.ranges.{_quote(key)}"
        if not isinstance(lohi, list) or len(lohi) != 2:
            raise ParameterError(f"{w}: must be [low, high], got {_fmt(lohi)}")
        lo, hi = _real(f"{w}[0]", lohi[0]), _real(f"{w}[1]", lohi[1])
        if lo >= hi:
            raise ParameterError(f"{w}: low must be < high, got [{lo!r}, {hi!r}]")
        ranges[key] = [lo, hi]
    log = raw.get("log", [])
    if not isinstance(log, list) or not all(isinstance(k, str) for k in log):
        raise ParameterError(f"{where}.log: must be a list of keys of ranges, got {_fmt(log)}")
    for i, key in enumerate(log):
        if key not in ranges:
            raise ParameterError(
                f"{where}.log[{i}]: {key!r} is not a key of ranges {sorted(ranges)}"
                f"{_did_you_mean(key, list(ranges))}"
            )
        if ranges[key][0] <= 0.0:
            raise ParameterError(
                f"{where}.ranges.{_quote(key)}: a log-scale range must have low > 0, got "
                f"{ranges[key]}"
            )
    if len(set(log)) != len(log):
        raise ParameterError(f"{where}.log: a key is given twice, got {log}")
    return {"method": method, "n": n, "seed": seed, "ranges": ranges, "log": list(log)}


def _flatten_ranges(table: Mapping[str, Any], prefix: str, out: dict[str, Any]) -> None:
    for key, value in table.items():
        path = f"{prefix}.{key}" if prefix else key
        if isinstance(value, Mapping):
            _flatten_ranges(value, path, out)
        elif path in out:
            raise ParameterError(f"sweep.sample.ranges.{_quote(path)}: the key is given twice")
        else:
            out[path] = value


def _samples(sample: Mapping[str, Any]) -> list[list[float]]:
    """The sample points, ``n`` lists of one value per key of ``ranges`` (in order)."""
    n = sample["n"]
    keys = list(sample["ranges"])
    rng = np.random.default_rng(sample["seed"])
    if sample["method"] == "random":
        u = rng.random((n, len(keys)))
    else:  # Latin hypercube: one sample in each of n strata per key, strata paired at random
        u = np.empty((n, len(keys)))
        for j in range(len(keys)):
            u[:, j] = (rng.permutation(n) + rng.random(n)) / n
    out = np.empty_like(u)
    for j, key in enumerate(keys):
        lo, hi = sample["ranges"][key]
        if key in sample["log"]:
            out[:, j] = np.exp(math.log(lo) + u[:, j] * (math.log(hi) - math.log(lo)))
        else:
            out[:, j] = lo + u[:, j] * (hi - lo)
    return [[float(x) for x in row] for row in out]


# --- the experiment --------------------------------------------------------------------------
@dataclass(frozen=True)
class Experiment:
    """One experiment file, read and checked: a run and the sweep over it.

    Attributes
    ----------
    name : str
        The file's ``name``, else its stem, else ``"experiment"``.
    run : dict
        The resolved ``[run]`` table (every default filled in), JSON-ready.
    sweep : dict
        The sweep, normalised: ``{"grid": {key: [values]}, "sample": {...} or None}``
        (empty grid and no sample: a single run).
    description : str
        The file's ``description``.
    source : str or None
        The file the experiment was read from.
    """

    name: str
    run: dict[str, Any]
    sweep: dict[str, Any]
    description: str = ""
    source: str | None = field(default=None, compare=False)
    _specs: tuple[str, ...] = field(default=(), repr=False, compare=False)
    _points: tuple[tuple[Any, ...], ...] = field(default=(), repr=False, compare=False)
    _digest: str = field(default="", repr=False, compare=False)
    _document: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    def __len__(self) -> int:
        return len(self._specs)

    def to_dict(self) -> dict[str, Any]:
        """The experiment as written (``name``, ``description``, ``run``, ``sweep``), JSON-ready.

        :meth:`from_dict` of it gives this experiment back (the same :meth:`digest`).
        """
        return json.loads(_dump(self._document))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Experiment:
        """The experiment of a :meth:`to_dict` document (or of any parsed TOML file)."""
        return load_experiment(data)

    @property
    def n_runs(self) -> int:
        """Number of runs."""
        return len(self._specs)

    def specs(self) -> list[dict[str, Any]]:
        """One fully resolved run table per run, in a fixed order (fresh copies)."""
        return [json.loads(s) for s in self._specs]

    def spec(self, i: int) -> dict[str, Any]:
        """The resolved run table of run ``i``."""
        return json.loads(self._specs[i])

    def swept_columns(self) -> list[str]:
        """The swept keys (dotted paths into [run]), grid keys then sampled keys."""
        cols = list(self.sweep["grid"])
        if self.sweep["sample"] is not None:
            cols.extend(self.sweep["sample"]["ranges"])
        return cols

    def swept_values(self, i: int) -> dict[str, Any]:
        """Dotted key -> value of run ``i``, for the swept keys."""
        return dict(zip(self.swept_columns(), self._points[i], strict=True))

    def digest(self) -> str:
        """SHA-256 (hex) of the canonical JSON of the resolved run and the expanded sweep.

        Formatting, comments, key order and defaults written out or left out
        do not change it; any change of a run does.
        """
        return self._digest

    def runs(self) -> list[Any]:
        """A :class:`tacitarm.Run` per run (:func:`build_run` of each spec)."""
        return [build_run(s) for s in self.specs()]

    def total_steps(self) -> int:
        """Arm steps over all runs."""
        return sum(round(s["duration_s"] / s["dt_s"]) for s in self.specs())

    def estimated_seconds(self, threads: int | None = None) -> float:
        """Wall time the runs take on ``threads`` threads [s], from measured costs.

        Each arm step costs :data:`STEP_COST_S` (76 ns, native engine,
        semi-implicit Euler, per-cycle records, measured on a 2-core machine;
        times :data:`COST_FACTORS` for RK4 and MuJoCo) and each run
        :data:`RUN_OVERHEAD_S` (0.25 ms: building, tables, classification,
        store) besides, and the sweep :data:`FIXED_OVERHEAD_S` (0.5 s); the
        runs share the threads. Neither the start of the process (about 1 s)
        nor a first compile of a new kind of run (up to a minute, then cached
        on disk) is included. Runs whose cost depends on their course (an arm
        flung out of reach, a diverging run stopped early) make the true time
        differ: the load-by-direction atlas took a fifth to a third longer than
        estimated.

        Parameters
        ----------
        threads : int, optional
            Threads over runs (default: the CPU count).
        """
        if threads is None:
            threads = os.cpu_count() or 1
        threads = _int("threads", threads, minimum=1)
        total = 0.0
        longest = 0.0
        for s in self.specs():
            f = COST_FACTORS[(s["engine"], s["integrator"])]
            c = f * STEP_COST_S * round(s["duration_s"] / s["dt_s"])
            total += c
            longest = max(longest, c)
        return max(total / threads, longest) + RUN_OVERHEAD_S * self.n_runs + FIXED_OVERHEAD_S

    def describe_changes(self, other: Experiment) -> list[str]:
        """What differs from ``other`` (an earlier version), one line per change.

        Empty when both expand to the same runs (the same :meth:`digest`).
        """
        if not isinstance(other, Experiment):
            raise ParameterError(f"other must be an Experiment, got {type(other).__name__}")
        if self.digest() == other.digest():
            return []
        out: list[str] = []
        a, b = _flat(other.run, "run"), _flat(self.run, "run")
        for key in dict.fromkeys([*a, *b]):
            if key not in a:
                out.append(f"{key}: added, {_fmt(b[key])}")
            elif key not in b:
                out.append(f"{key}: removed (was {_fmt(a[key])})")
            elif a[key] != b[key]:
                out.append(f"{key}: {_fmt(a[key])} -> {_fmt(b[key])}")
        ca, cb = other.swept_columns(), self.swept_columns()
        if ca != cb:
            out.append(f"swept keys: {ca} -> {cb}")
        ga, gb = other.sweep["grid"], self.sweep["grid"]
        for key in gb:
            if key in ga and ga[key] != gb[key]:
                out.append(f"{_sweep_path(key)}: {_fmt(ga[key])} -> {_fmt(gb[key])}")
        sa, sb = other.sweep["sample"], self.sweep["sample"]
        if sa != sb and sa is not None and sb is not None:
            for key in dict.fromkeys([*sa, *sb]):
                if sa.get(key) != sb.get(key):
                    out.append(f"sweep.sample.{key}: {_fmt(sa.get(key))} -> {_fmt(sb.get(key))}")
        elif sa != sb:
            out.append(f"sweep.sample: {'added' if sa is None else 'removed'}")
        if self.n_runs != other.n_runs:
            out.append(f"number of runs: {other.n_runs} -> {self.n_runs}")
        if not out:  # the same tables, other runs (a swept controller with other defaults)
            for i, (x, y) in enumerate(zip(other._specs, self._specs, strict=False)):
                if x != y:
                    fa, fb = _flat(json.loads(x), "run"), _flat(json.loads(y), "run")
                    diff = [k for k in dict.fromkeys([*fa, *fb]) if fa.get(k) != fb.get(k)]
                    k = diff[0] if diff else "run"
                    out.append(
                        f"run {i}: {k}: {_fmt(fa.get(k))} -> {_fmt(fb.get(k))} (the resolved "
                        "runs differ)"
                    )
                    break
        return out or ["the resolved runs differ"]


def _flat(d: Mapping[str, Any], prefix: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, x in d.items():
        key = f"{prefix}.{k}"
        if isinstance(x, Mapping):
            out.update(_flat(x, key))
        else:
            out[key] = x
    return out


# --- loading ---------------------------------------------------------------------------------
_TOP_KEYS = ("name", "description", "run", "sweep")


def _read(source: Any) -> tuple[dict[str, Any], str | None]:
    if isinstance(source, Mapping):
        return dict(source), None
    if isinstance(source, os.PathLike) or (
        isinstance(source, str) and "\n" not in source and source.strip().endswith(".toml")
    ):
        path = Path(source)
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise ParameterError(f"experiment file {str(path)!r} does not exist") from None
        except IsADirectoryError:
            raise ParameterError(f"experiment file {str(path)!r} is a folder") from None
        except UnicodeDecodeError as exc:
            raise ParameterError(
                f"experiment file {str(path)!r} is not UTF-8 text: {exc}"
            ) from None
        return _parse_toml(text, str(path)), str(path)
    if isinstance(source, str):
        return _parse_toml(source, "experiment text"), None
    raise ParameterError(
        f"an experiment is a TOML file's path, its text or a mapping, got {type(source).__name__}"
    )


def _parse_toml(text: str, what: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{what} is not valid TOML: {exc}") from None


def load_experiment(source: str | os.PathLike[str] | Mapping[str, Any]) -> Experiment:
    """Read and check an experiment file.

    Parameters
    ----------
    source : str, path-like or mapping
        A path (a :class:`~pathlib.Path`, or a one-line string ending in
        ``.toml``), the TOML text itself, or the mapping ``tomllib`` would give.

    Returns
    -------
    Experiment

    Raises
    ------
    ParameterError
        For any mistake, naming the key path, the value and what is allowed.
    """
    data, path = _read(source)
    _unknown("experiment", data, _TOP_KEYS, " at the top level")
    name = data.get("name", Path(path).stem if path else "experiment")
    if not isinstance(name, str) or not name.strip():
        raise ParameterError(f"name: must be a non-empty string, got {_fmt(name)}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ParameterError(f"description: must be a string, got {_fmt(description)}")
    raw = _table("run", data.get("run", {}))
    base = resolve_run(raw)  # every key known, every value checked: raw is JSON-ready
    grid: dict[str, list[Any]] = {}
    paths: dict[str, list[str | int]] = {}
    sample = None
    if "sweep" in data:
        sweep_raw = _table("sweep", data["sweep"])
        if not sweep_raw:
            raise ParameterError(
                "sweep: is empty; give at least one key (a dotted path into [run]) or leave "
                "[sweep] out for a single run"
            )
        flat: dict[str, Any] = {}
        _flatten_sweep(sweep_raw, "", flat, "sweep")
        if "sample" in sweep_raw:
            sample = _parse_sample(sweep_raw["sample"])
        for key, value in flat.items():
            paths[key] = _check_path(key, _sweep_path(key))
            grid[key] = _expand_values(_sweep_path(key), value)
        if sample is not None:
            for key in sample["ranges"]:
                w = f"sweep.sample.ranges.{_quote(key)}"
                if key in grid:
                    raise ParameterError(f"{w}: {key!r} is swept twice, in [sweep] and here")
                paths[key] = _check_path(key, w)
        keys = list(paths)
        for a in keys:
            for b in keys:
                if a != b and b.startswith(a + "."):
                    raise ParameterError(
                        f"{_sweep_path(b)}: overlaps {_sweep_path(a)} (one key inside the other)"
                    )
        total = math.prod(len(x) for x in grid.values()) * (sample["n"] if sample else 1)
        if total > MAX_RUNS:
            raise ParameterError(
                f"sweep: expands to {total} runs, more than the {MAX_RUNS} allowed"
            )
        # each value on its own, so that a message names its place in the file
        for key, values in grid.items():
            for i, value in enumerate(values):
                _check_value(raw, paths[key], value, _sweep_path(key, i))
        if sample is not None:
            for key, (lo, hi) in sample["ranges"].items():
                w = f"sweep.sample.ranges.{_quote(key)}"
                _check_real_target(base, paths[key], w)
                for x in (lo, hi):
                    _check_value(raw, paths[key], x, w)
    points = _points(grid, sample)
    cols = list(grid) + (list(sample["ranges"]) if sample else [])
    specs: list[str] = []
    for i, point in enumerate(points):
        changes = [(paths[k], x) for k, x in zip(cols, point, strict=True)]
        where = "run" if not cols else f"run {i} of the sweep ({_point_text(cols, point)}): run"
        specs.append(_dump(_apply(raw, changes, where)))
    sweep = {"grid": grid, "sample": sample}
    digest = hashlib.sha256(
        _canonical({"run": base, "sweep": sweep, "specs": [json.loads(s) for s in specs]}).encode()
    ).hexdigest()
    return Experiment(
        name=name,
        run=base,
        sweep=sweep,
        description=description,
        source=path,
        _specs=tuple(specs),
        _points=tuple(tuple(p) for p in points),
        _digest=digest,
        _document=_document(name, description, raw, data.get("sweep")),
    )


def _document(name: str, description: str, raw: Any, sweep: Any) -> dict[str, Any]:
    doc = {"name": name, "description": description, "run": raw}
    if sweep is not None:
        doc["sweep"] = sweep
    return json.loads(_dump(doc))


def _point_text(cols: list[str], point: tuple[Any, ...]) -> str:
    return ", ".join(f"{k} = {_fmt(x)}" for k, x in zip(cols, point, strict=True))


def _check_value(raw: Mapping[str, Any], parts: list[str | int], value: Any, where: str):
    if isinstance(value, Mapping):
        raise ParameterError(f"{where}: a swept value must not be a table, got {_fmt(value)}")
    try:
        _apply(raw, [(parts, value)], "run")
    except ParameterError as exc:
        raise ParameterError(f"{where}: {exc}") from None


def _check_real_target(base: Mapping[str, Any], parts: list[str | int], where: str) -> None:
    node: Any = base
    for p in parts:
        if isinstance(p, int) and isinstance(node, list) and p < len(node):
            node = node[p]
        elif isinstance(p, int) and _is_number(node):
            pass  # a scalar gain, indexed per joint
        elif isinstance(p, str) and isinstance(node, Mapping) and p in node:
            node = node[p]
        else:
            return  # the value check names what is wrong
    dotted = "run." + ".".join(map(str, parts))
    if not isinstance(node, float):
        raise ParameterError(
            f"{where}: only a key that holds a real number can be sampled; {dotted} holds "
            f"{_fmt(node)}"
        )


def _points(grid: Mapping[str, list[Any]], sample: Mapping[str, Any] | None):
    axes = list(grid.values())
    inner = _samples(sample) if sample is not None else [[]]
    return [(*g, *s) for g in itertools.product(*axes) for s in inner]


_register_paper_controllers()
