"""The ``[run]`` table of an experiment file: checked, defaults filled in, built into a Run.

See :mod:`tacitarm.spec` for the keys.
"""

from __future__ import annotations

import collections
import functools
import itertools
import json
import math
import threading
from collections.abc import Mapping, Sequence
from typing import Any

from tacitarm._validation import ParameterError, _fmt, whole_steps
from tacitarm._validation import choice_at as _choice
from tacitarm._validation import int_at as _int
from tacitarm._validation import quote_key as _quote
from tacitarm._validation import real_at as _real
from tacitarm._validation import table_at as _table
from tacitarm._validation import unknown_keys as _unknown
from tacitarm._validation import vector_at as _vector
from tacitarm.arm.model import ArmParams
from tacitarm.controllers import CONTROLLERS
from tacitarm.engines import ENGINES, engine_names, engine_options
from tacitarm.engines.fields import FIELDS
from tacitarm.paper import PAPER_DURATION
from tacitarm.paper.setup import posture_deg
from tacitarm.simulation.batch import INTEGRATORS, MAX_STEPS, Run, parse_record
from tacitarm.spec._arm import (
    _ARM_KEYS,
    _ARMS,
    ARM_TABLE_KEYS,
    arm_cached,
    arm_part,
    arm_values,
)
from tacitarm.tasks import TASKS


# --- messages --------------------------------------------------------------------------------
def _sweep_path(key: str, index: int | None = None) -> str:
    return f"sweep.{_quote(key)}" + ("" if index is None else f"[{index}]")


# --- the [run] table -------------------------------------------------------------------------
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
    "engine_options",
    "record",
    "max_speed",
    "delay_s",
    "motor_noise",
    "seed",
    "labels",
)
RUN_KEYS = (*ARM_TABLE_KEYS, *_COMMON_KEYS[1:])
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
    return arm_values(raw, where, arm)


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
    if steps > MAX_STEPS:
        raise ParameterError(
            f"{where}.duration_s and {where}.dt_s: a run is at most {MAX_STEPS:.0e} steps "
            f"(duration_s / dt_s), got {duration!r} s / {dt!r} s = {steps:.3g} steps"
        )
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
    if "engine_options" in raw:
        # checked by the engine's schema, every default filled in; in the resolved table
        # only when it differs from the engine's defaults (the same run as without it, and
        # the same digest)
        options = engine_options(out["engine"], raw["engine_options"], f"{where}.engine_options")
        if options != engine_options(out["engine"]):
            out["engine_options"] = options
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
    # optional keys: in the resolved table only when given (a table without them, and
    # its digest, is what it was before they existed)
    if "delay_s" in raw:
        delay = _real(f"{where}.delay_s", raw["delay_s"], "s", nonnegative=True, maximum=1.0)
        if whole_steps(delay, dt, minimum=0) is None:
            raise ParameterError(
                f"{where}.delay_s: must be a whole number of steps of dt_s = {dt!r}, got {delay!r}"
            )
        out["delay_s"] = delay
    if "motor_noise" in raw:
        out["motor_noise"] = _real(
            f"{where}.motor_noise", raw["motor_noise"], nonnegative=True, maximum=1e3
        )
    if "seed" in raw:
        out["seed"] = _int(f"{where}.seed", raw["seed"], minimum=0, maximum=2**63 - 1)
    if "labels" in raw:
        labels = _table(f"{where}.labels", raw["labels"])
        for key, value in labels.items():
            bad = not isinstance(value, (str, int, float)) or isinstance(value, bool)
            if bad or (isinstance(value, float) and not math.isfinite(value)):
                raise ParameterError(
                    f"{where}.labels.{_quote(key)}: must be a string or a number, "
                    f"got {_fmt(value)}"
                )
        out["labels"] = dict(labels)
    _check_objects(out, where)
    return out


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def build_arm(table: Mapping[str, Any], where: str = "run") -> ArmParams:
    """The arm that the arm keys of a ``[run]`` table describe (the one builder of arms).

    Parameters
    ----------
    table : mapping
        The arm keys of a run table (``arm``, ``segments``, ``joint_names``,
        ``body_mass_kg``, ``n_links``, ``com``, ``mass_scale``, ``load_kg``
        [kg], ``damping`` [N m s/rad], ``armature`` [kg m^2],
        ``load_inertia_kg_m2`` [kg m^2]; see :mod:`tacitarm.spec`); other keys
        of a run table are allowed and ignored.
    where : str
        The path an error names (``"run"``).

    Returns
    -------
    ArmParams
        The arm a run of this table simulates (memoised: equal tables give
        one object).

    Raises
    ------
    tacitarm.ParameterError
        Naming the key, the value and what is allowed.
    """
    out, _ = _resolve_arm(_table(where, table), where)
    return arm_cached(arm_part(out))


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
        ("arm", lambda: arm_cached(arm_part(spec))),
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
    so a plugin's parts are described as well as the built-in ones. Settings
    that differ from the paper's (the step, integrator, engine, a sensory delay,
    motor noise, the joints' damping and armature, the load's inertia) follow
    the duration, so that two different runs never read alike.
    """
    s = resolve_run(spec)
    ctrl = CONTROLLERS.get(s["controller"]).summary(s["gains"])
    what = TASKS.get(s["task"]["kind"]).summary(s["task"])
    fld = FIELDS.get(s["field"]["kind"]).summary(s["field"])
    if fld:
        what += f", {fld}"
    extras = []
    if s["dt_s"] != 1e-3:
        extras.append(f"dt {s['dt_s']:g} s")
    if s["integrator"] != INTEGRATORS[0]:
        extras.append(s["integrator"])
    if "engine_options" in s:
        part = ENGINES.get(s["engine"])
        phrase = part.summary(s["engine_options"])
        if "summary" in part.meta:  # the engine's own phrase: what differs from its defaults
            phrase = f"{s['engine']} ({phrase})" if phrase else s["engine"]
        extras.append(f"engine {phrase}")
    elif s["engine"] != "native":
        extras.append(f"engine {s['engine']}")
    for key, label, unit in (
        ("damping", "damping", "N m s/rad"),
        ("armature", "armature", "kg m^2"),
    ):
        if key in s:
            values = s[key]
            same = len(set(values)) == 1
            text = f"{values[0]:g}" if same else "/".join(f"{x:g}" for x in values)
            extras.append(f"{label} {text} {unit}")
    if "load_inertia_kg_m2" in s:
        extras.append(f"load inertia {s['load_inertia_kg_m2']:g} kg m^2")
    if "delay_s" in s:
        extras.append(f"delay {s['delay_s']:g} s")
    if "motor_noise" in s:
        extras.append(f"motor noise {s['motor_noise']:g} (seed {s.get('seed', 0)})")
    return (
        f"{ctrl}; {s['arm']} arm, load {s['load_kg']:g} kg (times {s['mass_scale']:g}); "
        f"{what}; {s['duration_s']:g} s" + "".join(f", {x}" for x in extras)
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
        With a fresh controller of its own; ``meta`` holds ``controller_name``;
        ``engine_options`` the table's (a copy), ``None`` where it has none.
        ``spec["record"]`` is not part of a Run: pass it to ``simulate_batch``.
    """

    s = spec if resolved else resolve_run(spec)
    controller = _controller_object(s)
    return Run(
        arm=arm_cached(arm_part(s)),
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
        meta={**s.get("labels", {}), "controller_name": s["controller"]},
        delay=s.get("delay_s"),
        motor_noise=s.get("motor_noise"),
        seed=s.get("seed", 0),
        engine_options=dict(s["engine_options"]) if "engine_options" in s else None,
    )
