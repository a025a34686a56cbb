"""The one description of a run: :class:`RunSpec`, and its TOML text."""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping
from typing import Any

from tacitarm._registry import load_plugins
from tacitarm._validation import ParameterError, _fmt
from tacitarm._validation import did_you_mean as _did_you_mean
from tacitarm._validation import quote_key as _quote
from tacitarm.controllers import CONTROLLERS
from tacitarm.engines import ENGINES
from tacitarm.engines.fields import FIELDS
from tacitarm.spec.experiment import load_experiment
from tacitarm.spec.run import (
    RUN_KEYS,
    _canonical,
    _dump,
    build_run,
    describe_spec,
    resolve_run,
)
from tacitarm.tasks import TASKS


# --- the one description of a run ----------------------------------------------------------
class RunSpec:
    """One run, described once: what an experiment file's ``[run]`` table says, checked.

    A run spec holds the run's table with every default filled in and every
    value checked (:func:`resolve_run`): the arm (``"paper"``, ``"de_leva"``
    or ``"custom"`` segments, ``mass_scale``, ``load_kg`` [kg]), the
    controller by its registered name with its ``gains``, the ``task`` and
    ``field`` tables, the start posture ``q0_deg`` [deg] and velocities
    ``qd0_deg_s`` [deg/s], ``duration_s`` and ``dt_s`` [s], the integrator,
    the engine, the ``record``, ``max_speed`` [rad/s], and when given the
    sensory ``delay_s`` [s], the ``motor_noise`` [-] with its ``seed`` and
    ``labels``. Every default is the paper's (:mod:`tacitarm.paper`).

    It is frozen and compares by its table. :meth:`to_dict` and
    :meth:`from_dict` round-trip exactly, and so do :meth:`to_toml` and
    :meth:`from_toml` (the TOML text carries the ``[plugins] modules`` that
    register its parts, :attr:`plugins`); :meth:`describe` is the one line the command line
    and the reports print; :meth:`to_run` builds the :class:`tacitarm.Run`
    (fresh parts) that :func:`tacitarm.simulate` and
    :func:`tacitarm.simulate_batch` run (both take a run spec directly).

    Parameters
    ----------
    table : mapping, optional
        A ``[run]`` table; keys left out take their defaults.
    **keys
        Keys of the table, given directly (they replace those of ``table``).

    Examples
    --------
    >>> spec = RunSpec(controller="pd", duration_s=10.0)
    >>> spec.describe()
    'pd (k 20 N/m); paper arm, load 0 kg (times 0.3); line tilted 0 deg at 0.5 Hz; 10 s'
    >>> RunSpec.from_toml(spec.to_toml()) == spec
    True
    """

    __slots__ = ("_loaded", "_table", "_text")

    def __init__(self, table: Mapping[str, Any] | None = None, /, **keys: Any) -> None:
        raw = {**dict(table or {}), **keys}
        resolved = resolve_run(raw)
        object.__setattr__(self, "_text", _dump(resolved))
        object.__setattr__(self, "_table", resolved)
        object.__setattr__(self, "_loaded", ())

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"RunSpec is frozen: use replace({name}=...) for a changed copy")

    def __getattr__(self, name: str) -> Any:
        table = object.__getattribute__(self, "_table")
        if name in RUN_KEYS:
            value = table.get(name)
            return json.loads(json.dumps(value)) if isinstance(value, (dict, list)) else value
        raise AttributeError(f"RunSpec has no key {name!r}; its keys are {sorted(table)}")

    def __eq__(self, other: object) -> bool:
        return isinstance(other, RunSpec) and other._text == self._text

    def __hash__(self) -> int:
        return hash(self._text)

    def __repr__(self) -> str:
        return f"RunSpec({self.describe()!r})"

    def __reduce__(self):
        return (_unpickle, (self.to_dict(), self.plugins))

    @property
    def plugins(self) -> tuple[str, ...]:
        """The modules that register this run's parts, for an experiment file's ``[plugins]``.

        Those named by the ``[plugins] modules`` of the text :meth:`from_toml`
        read, then the module outside tacitarm of each part the run uses (its
        controller, task, field and engine, in that order, as registered);
        ``()`` for a run of tacitarm's own parts. A part registered in
        ``__main__`` has no module another process can import and is left
        out. The modules are not part of the run: two specs of the same table
        compare equal whatever their plugins.
        """
        table = self._table
        found = list(self._loaded)
        for registry, name in (
            (CONTROLLERS, table["controller"]),
            (TASKS, table["task"]["kind"]),
            (FIELDS, table["field"]["kind"]),
            (ENGINES, table["engine"]),
        ):
            module = registry.get(name).module
            if module and module != "__main__" and module.split(".")[0] != "tacitarm":
                found.append(module)
        return tuple(dict.fromkeys(found))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RunSpec:
        """The run spec of a ``[run]`` table (for example one of :meth:`Experiment.specs`)."""
        return cls(data)

    def to_dict(self) -> dict[str, Any]:
        """The resolved table: plain JSON-ready values, every key written out (a fresh copy)."""
        return json.loads(self._text)

    @classmethod
    def from_toml(cls, source: str | os.PathLike[str]) -> RunSpec:
        """The run spec of a TOML text or file with a ``[run]`` table and nothing to sweep."""
        exp = load_experiment(source)
        if exp.n_runs != 1:
            raise ParameterError(
                f"a run spec is one run; this experiment has {exp.n_runs} (a [sweep] table): "
                "use load_experiment and Experiment.specs for a sweep"
            )
        spec = cls(exp.spec(0))
        object.__setattr__(spec, "_loaded", tuple(exp.plugins))
        return spec

    def to_toml(self) -> str:
        """The run as an experiment file: its ``[run]`` table (TOML text).

        A run whose parts come from plugin modules begins with their
        ``[plugins] modules`` table (:attr:`plugins`), so that
        :meth:`from_toml` imports them before it reads the run.
        """
        run = _toml_table("run", self.to_dict())
        plugins = self.plugins
        if not plugins:
            return run
        return _toml_table("plugins", {"modules": list(plugins)}) + "\n" + run

    def replace(self, **changes: Any) -> RunSpec:
        """A checked copy with ``changes``; a table (``gains={"k": 30.0}``) is merged key by key.

        What depends on a changed choice starts from its own defaults, unless
        given too: a changed ``controller`` its gains, a changed ``task`` or
        ``field`` kind its table, a changed task kind the run's length (a
        centre-out task lasts its trials), a changed ``arm`` its recipe (centres
        of mass, mass scale, segments). A changed ``engine`` keeps only the
        ``engine_options`` that the new engine has too (by name) and drops the
        others: ``replace(engine="native")`` of a run on ODE with a quick
        stepper is the native run, without options; ``engine_options`` given
        with it are merged into those kept.
        """
        table = self.to_dict()
        new_engine = changes.get("engine", self._table["engine"])
        if new_engine != self._table["engine"] and "engine_options" in table:
            keys = ENGINES.get(new_engine, "run.engine").keys
            kept = {k: x for k, x in table["engine_options"].items() if k in keys}
            if kept:
                table["engine_options"] = kept
            else:
                del table["engine_options"]
        if "arm" in changes and changes["arm"] != self._table["arm"]:
            for key in ("segments", "body_mass_kg", "n_links", "com", "mass_scale"):
                if key not in changes:
                    table.pop(key, None)
        new_task = changes.get("task")
        if (
            isinstance(new_task, Mapping)
            and new_task.get("kind", self._table["task"]["kind"]) != self._table["task"]["kind"]
            and "duration_s" not in changes
        ):
            table.pop("duration_s", None)
        for key, value in changes.items():
            if key not in RUN_KEYS:
                raise ParameterError(
                    f"RunSpec has no key {key!r}; the keys are {sorted(RUN_KEYS)}"
                    f"{_did_you_mean(key, RUN_KEYS)}"
                )
            if isinstance(value, Mapping) and isinstance(table.get(key), dict):
                old = table[key]
                if "kind" in value and value["kind"] != old.get("kind"):
                    table[key] = dict(value)
                else:
                    table[key] = {**old, **value}
            else:
                table[key] = value
        if "controller" in changes and changes["controller"] != self._table["controller"]:
            table["gains"] = dict(changes.get("gains", {}))
        if {"arm", "segments", "n_links"} & set(changes):
            # another number of joints: the per-joint settings start from their defaults
            n_old = len(self._table["q0_deg"])
            bare = {k: x for k, x in table.items() if k not in ("q0_deg", "qd0_deg_s", "gains")}
            bare["controller"] = table["controller"]
            n_new = len(resolve_run(bare)["q0_deg"])
            if n_new != n_old:
                for key in ("q0_deg", "qd0_deg_s"):
                    if key not in changes:
                        table.pop(key, None)
                if "gains" not in changes:  # keep the gains that are one number for all joints
                    table["gains"] = {
                        k: x for k, x in table["gains"].items() if not isinstance(x, list)
                    }
        spec = RunSpec(table)
        object.__setattr__(spec, "_loaded", self._loaded)
        return spec

    def describe(self) -> str:
        """One line: controller and gains, arm and load, task, field and duration."""
        return describe_spec(self._table)

    def digest(self) -> str:
        """SHA-256 (hex) of the canonical table: equal specs, equal digests."""
        return hashlib.sha256(_canonical(self._table).encode()).hexdigest()

    def to_run(self):
        """A :class:`tacitarm.Run` with fresh parts (:func:`build_run`)."""
        return build_run(self._table, resolved=True)


def _unpickle(table: Mapping[str, Any], plugins: tuple[str, ...]) -> RunSpec:
    """A pickled :class:`RunSpec`, its plugin modules imported first (another process)."""
    load_plugins(list(plugins), "RunSpec plugins")
    spec = RunSpec(table)
    object.__setattr__(spec, "_loaded", tuple(plugins))
    return spec


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)  # the shortest text that reads back as the same double
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string: JSON's escapes are TOML's
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(x) for x in value) + "]"
    if isinstance(value, Mapping):
        inner = ", ".join(f"{_quote(str(k))} = {_toml_value(x)}" for k, x in value.items())
        return "{ " + inner + " }" if inner else "{}"
    raise ParameterError(f"cannot write {_fmt(value)} as TOML")


def _toml_table(name: str, table: Mapping[str, Any]) -> str:
    """``table`` as TOML: its plain keys under ``[name]``, its tables as ``[name.key]``."""
    head = [f"[{name}]"]
    subs = []
    for key, value in table.items():
        if isinstance(value, Mapping):
            subs.append(_toml_table(f"{name}.{_quote(str(key))}", value))
        else:
            head.append(f"{_quote(str(key))} = {_toml_value(value)}")
    return "\n\n".join(["\n".join(head), *(sub.rstrip("\n") for sub in subs)]) + "\n"
