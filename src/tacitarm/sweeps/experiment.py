"""Experiment files: one run, or a sweep of runs, described in TOML.

An experiment file has an optional top-level ``name``, an optional
``description``, an optional ``[plugins]`` table (``modules = ["mypkg.parts"]``:
modules imported first, that register the file's own controllers, tasks,
fields or engines), a ``[run]`` table and an optional ``[sweep]`` table. Every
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
    A registered controller (``tacitarm.controllers.CONTROLLERS``; default ``"tacit"``).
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

import collections
import functools
import hashlib
import itertools
import json
import logging
import math
import os
import re
import threading
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tacitarm._registry import load_plugins
from tacitarm._validation import ParameterError, _fmt, whole_steps
from tacitarm._validation import choice_at as _choice
from tacitarm._validation import did_you_mean as _did_you_mean
from tacitarm._validation import int_at as _int
from tacitarm._validation import is_number as _is_number
from tacitarm._validation import quote_key as _quote
from tacitarm._validation import real_at as _real
from tacitarm._validation import table_at as _table
from tacitarm._validation import unknown_keys as _unknown
from tacitarm._validation import vector_at as _vector
from tacitarm.arm.anthropometry import de_leva_arm
from tacitarm.arm.model import ArmParams, Segment
from tacitarm.controllers import CONTROLLERS
from tacitarm.engines import ENGINES, engine_names
from tacitarm.engines.fields import FIELDS
from tacitarm.paper import PAPER_DURATION, paper_arm
from tacitarm.paper.setup import posture_deg
from tacitarm.simulation.batch import INTEGRATORS, Run, parse_record
from tacitarm.tasks import TASKS

__all__ = [
    "FIXED_OVERHEAD_S",
    "MAX_RUNS",
    "RUN_OVERHEAD_S",
    "STEP_COST_S",
    "Experiment",
    "build_run",
    "check_sweep",
    "describe_spec",
    "load_experiment",
    "resolve_run",
    "trust_resolved",
]

#: The most runs one experiment may expand to.
log = logging.getLogger(__name__)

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


def step_cost_factor(engine: str, integrator: str) -> float:
    """Cost of an arm step relative to :data:`STEP_COST_S` on ``engine`` with ``integrator``.

    Read from the engine's registration (meta ``costs``, measured where it is
    registered). An engine that states no cost for the integrator counts as
    the native Euler step (1.0), with one log message saying so.
    """
    costs = ENGINES.get(engine, "run.engine").meta.get("costs", {})
    if integrator not in costs:
        log.warning(
            "engine %r states no step cost for integrator %r; the estimate counts it as 1",
            engine,
            integrator,
        )
        return 1.0
    return float(costs[integrator])


_MISSING = object()
_SPEC_KEYS = ("linspace", "geomspace", "logspace", "range", "values")
_MAX_JOINTS = 20
_SIG = 12  # significant digits of generated sweep values


# --- messages --------------------------------------------------------------------------------
def _sweep_path(key: str, index: int | None = None) -> str:
    return f"sweep.{_quote(key)}" + ("" if index is None else f"[{index}]")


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
_TABLES = ("gains", "task", "field")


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


def _resolve_part(registry: Any, where: str, raw: Any, default: str, n: int) -> dict[str, Any]:
    """A task's or field's table: its ``kind``, then that part's own schema."""
    raw = _table(where, raw)
    kind = raw.get("kind", default)
    part = registry.get(kind, f"{where}.kind")
    for key in raw:
        if key == "kind" or key in part.keys:
            continue
        others = [registry.get(o) for o in registry.names() if o != kind]
        if any(key in o.keys for o in others):
            raise ParameterError(
                f"{where}.{_quote(key)}: does not apply to kind = {kind!r}; its keys are "
                f"{sorted(('kind', *part.keys))}"
            )
    out = {"kind": kind, **part.resolve(where, raw, n, skip=("kind",))}
    check = part.meta.get("validate")
    if check is not None:
        check(where, out)
    return out


def _part_object(registry: Any, table: Mapping[str, Any]) -> Any:
    """Build the part a resolved task or field table describes."""
    return registry.get(table["kind"]).build(**{k: x for k, x in table.items() if k != "kind"})


def _resolve(raw: Any, where: str = "run") -> dict[str, Any]:
    raw = _table(where, raw)
    _unknown(where, raw, RUN_KEYS)
    out, n = _resolve_arm(raw, where)
    name = raw.get("controller", "tacit")
    part = CONTROLLERS.get(name, f"{where}.controller")
    out["controller"] = name
    out["gains"] = part.resolve(f"{where}.gains", raw.get("gains", {}), n)
    out["task"] = _resolve_part(TASKS, f"{where}.task", raw.get("task", {}), "line", n)
    out["field"] = _resolve_part(FIELDS, f"{where}.field", raw.get("field", {}), "none", n)
    task = _task_cached(_canonical(out["task"]))
    out["q0_deg"] = _vector(f"{where}.q0_deg", raw.get("q0_deg", posture_deg(n)), n, "deg")
    out["qd0_deg_s"] = _vector(f"{where}.qd0_deg_s", raw.get("qd0_deg_s", [0.0] * n), n, "deg/s")
    period = task.period
    default_duration = task.natural_duration() or PAPER_DURATION
    duration = _real(
        f"{where}.duration_s", raw.get("duration_s", default_duration), "s", positive=True
    )
    dt = _real(f"{where}.dt_s", raw.get("dt_s", 1e-3), "s", positive=True, maximum=1.0)
    per = whole_steps(period, dt, minimum=2)
    if per is None:
        what = task.segment_kind
        raise ParameterError(
            f"{where}.dt_s: must divide the task's {period:g} s {what} into a whole number "
            f"(>= 2) of steps, got {dt!r} ({period / dt:.6g} steps; for example 0.001 or 0.0005)"
        )
    steps = whole_steps(duration, dt, minimum=0)
    if steps is None:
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

    out["integrator"] = _choice(
        f"{where}.integrator", raw.get("integrator", "semi_implicit_euler"), INTEGRATORS
    )
    out["engine"] = _choice(f"{where}.engine", raw.get("engine", "native"), engine_names())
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
    return _part_object(TASKS, json.loads(text))


def _controller_object(spec: Mapping[str, Any]):
    return CONTROLLERS.get(spec["controller"]).build(**spec["gains"])


def _field_object(spec: Mapping[str, Any]):
    return _part_object(FIELDS, spec["field"])


def _check_objects(spec: Mapping[str, Any], where: str) -> None:
    """Build the arm, task, gains and field once: their own checks, prefixed by the path."""
    for part, make in (
        ("arm", lambda: _arm_cached(_arm_part(spec))),
        ("task", lambda: _task_cached(_canonical(spec["task"]))),
        ("gains", lambda: _controller_object(spec)),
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


def _forget() -> None:
    """A part was registered or removed: resolved tables and built parts may differ now."""
    _MEMO.cache_clear()
    _task_cached.cache_clear()


for _registry in (CONTROLLERS, TASKS, FIELDS, ENGINES):
    _registry.on_change(_forget)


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
def describe_spec(spec: Mapping[str, Any]) -> str:
    """One line: controller and gains, arm and load, task, field and duration of a run table.

    Each part's phrase comes from its registration (:meth:`tacitarm._registry.Part.summary`),
    so a plugin's parts are described as well as the built-in ones.
    """
    s = resolve_run(spec)
    ctrl = CONTROLLERS.get(s["controller"]).summary(s["gains"])
    what = TASKS.get(s["task"]["kind"]).summary(s["task"])
    fld = FIELDS.get(s["field"]["kind"]).summary(s["field"])
    if fld:
        what += f", {fld}"
    return (
        f"{ctrl}; {s['arm']} arm, load {s['load_kg']:g} kg (times {s['mass_scale']:g}); "
        f"{what}; {s['duration_s']:g} s"
    )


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

    s = spec if resolved else resolve_run(spec)
    controller = _controller_object(s)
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
        head: tuple(dict.fromkeys(itertools.chain(*(reg.get(n).keys for n in reg.names()))))
        for head, reg in (("gains", CONTROLLERS), ("task", TASKS), ("field", FIELDS))
    }
    sub["task"] = ("kind", *sub["task"])
    sub["field"] = ("kind", *sub["field"])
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
    plugins : tuple of str
        The modules of ``[plugins] modules``, imported before the runs were
        checked (they register the file's own parts); a worker that builds
        the runs imports them too.
    """

    name: str
    run: dict[str, Any]
    sweep: dict[str, Any]
    description: str = ""
    source: str | None = field(default=None, compare=False)
    plugins: tuple[str, ...] = ()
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
        times :func:`step_cost_factor` for RK4 and MuJoCo) and each run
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
            f = step_cost_factor(s["engine"], s["integrator"])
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
_TOP_KEYS = ("name", "description", "plugins", "run", "sweep")


def _load_file_plugins(data: Mapping[str, Any]) -> tuple[str, ...]:
    """Import the modules of an experiment file's ``[plugins]`` table."""
    if "plugins" not in data:
        return ()
    table = _table("plugins", data["plugins"])
    _unknown("plugins", table, ("modules",))
    return load_plugins(table.get("modules", []), "plugins.modules")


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
    plugins = _load_file_plugins(data)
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
        _document=_document(name, description, raw, data.get("sweep"), plugins),
        plugins=plugins,
    )


def _document(
    name: str, description: str, raw: Any, sweep: Any, plugins: tuple[str, ...] = ()
) -> dict[str, Any]:
    doc: dict[str, Any] = {"name": name, "description": description}
    if plugins:
        doc["plugins"] = {"modules": list(plugins)}
    doc["run"] = raw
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
