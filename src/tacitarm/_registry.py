"""One registry per kind of part, all of the same make, each with a parameter schema.

Controllers, tasks, force fields and engines are *parts*. Each kind has one
:class:`Registry` (``tacitarm.controllers.CONTROLLERS``,
``tacitarm.tasks.TASKS``, ``tacitarm.engines.fields.FIELDS``,
``tacitarm.engines.ENGINES``); a part registers in its own file with
:meth:`Registry.register`, naming its parameters (:class:`Param`: name,
unit, type, default, bounds). From that one schema come the validation of
experiment files, the command line's choices, ``describe()`` and the
documentation's tables.

A user's own parts live in their own module and register the same way; an
experiment file loads it with ``[plugins] modules = ["mypkg.parts"]`` and the
command line with ``--plugin mypkg.parts`` (:func:`load_plugins`). Installed
packages offer parts through the entry-point group ``tacitarm.parts``
(:data:`ENTRY_POINT_GROUP`): each entry point names a module, imported the
first time a registry is asked for a name it does not hold.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.metadata
import re
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from tacitarm import _validation as v

__all__ = [
    "ENTRY_POINT_GROUP",
    "MISSING",
    "Param",
    "Part",
    "Registry",
    "UnknownPartError",
    "load_entry_points",
    "load_plugins",
]

#: Entry-point group through which installed packages offer parts.
ENTRY_POINT_GROUP = "tacitarm.parts"

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_-]*$")
_TYPES = ("real", "int", "choice", "str", "bool", "point", "vector", "list", "gain", "matrix2")


class UnknownPartError(v.ParameterError):
    """A name that no registered part has (a typo, or a plugin that was not imported)."""


class _Missing:
    def __repr__(self) -> str:
        return "MISSING"


#: Default of a required parameter.
MISSING: Any = _Missing()


@dataclass(frozen=True)
class Param:
    """One parameter of a part, as an experiment file names it.

    Parameters
    ----------
    name : str
        The key in the part's table (for example ``"frequency_hz"``).
    type : {"real", "int", "choice", "str", "bool", "point", "vector", "list", "gain", "matrix2"}
        ``"point"`` is a 2-vector [m]; ``"vector"`` one number per joint;
        ``"list"`` a list of numbers of any length;
        ``"gain"`` a number (every joint) or one per joint, >= 0; ``"matrix2"``
        a 2x2 list of lists.
    unit : str
        SI unit, written as in the docs (``"Hz"``, ``"N m/rad"``); ``""`` for none.
    default : object
        The value when the key is absent; :data:`MISSING` for a required key;
        a callable ``default(n_joints)`` for a default that depends on the arm.
    minimum, maximum : float, optional
        Bounds, inclusive.
    positive : bool
        Must be > 0.
    choices : tuple of str
        The allowed values of a ``"choice"``.
    doc : str
        One line for listings and the docs.
    """

    name: str
    type: str = "real"
    unit: str = ""
    default: Any = MISSING
    minimum: float | None = None
    maximum: float | None = None
    positive: bool = False
    choices: tuple[str, ...] = ()
    doc: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise v.ParameterError(
                f"Param.name must be letters, digits, '_' or '-' (a letter first), "
                f"got {self.name!r}"
            )
        v.choice(f"Param {self.name!r} type", self.type, _TYPES)
        if self.type == "choice" and not self.choices:
            raise v.ParameterError(f"Param {self.name!r}: a choice needs its choices")

    @property
    def required(self) -> bool:
        """Whether the key must be given."""
        return self.default is MISSING

    def default_for(self, n_joints: int) -> Any:
        """The default for an arm of ``n_joints`` joints."""
        return self.default(n_joints) if callable(self.default) else self.default

    def check(self, where: str, value: Any, n_joints: int) -> Any:
        """Return ``value`` in its canonical form or raise naming ``where``.

        ``minimum``, ``maximum`` and ``positive`` hold for a number and for every
        element of a vector, list, gain or 2x2 matrix.
        """
        out = self._check(where, value, n_joints)
        if self.type in ("vector", "list", "gain", "matrix2") and (
            self.minimum is not None or self.maximum is not None or self.positive
        ):
            flat = out if isinstance(out, list) else [out]
            if flat and isinstance(flat[0], list):
                flat = [x for row in flat for x in row]
            unit = f" [{self.unit}]" if self.unit else ""
            for i, x in enumerate(flat):
                if self.positive and x <= 0.0:
                    raise v.ParameterError(f"{where}: every value must be > 0{unit}, got {x!r}")
                if self.minimum is not None and x < self.minimum:
                    raise v.ParameterError(
                        f"{where}: every value must be >= {self.minimum:g}{unit}, got {x!r} "
                        f"(element {i})"
                    )
                if self.maximum is not None and x > self.maximum:
                    raise v.ParameterError(
                        f"{where}: every value must be <= {self.maximum:g}{unit}, got {x!r} "
                        f"(element {i})"
                    )
        return out

    def _check(self, where: str, value: Any, n_joints: int) -> Any:
        t, u = self.type, self.unit
        nonneg = self.minimum is not None and self.minimum >= 0
        if t == "real":
            out = v.real_at(
                where, value, u, positive=self.positive, nonnegative=nonneg, maximum=self.maximum
            )
            if self.minimum is not None and out < self.minimum:
                raise v.ParameterError(
                    f"{where}: must be >= {self.minimum:g}{f' [{u}]' if u else ''}, "
                    f"got {v._fmt(value)}"
                )
            return out
        if t == "int":
            lo = int(self.minimum) if self.minimum is not None else -(2**63)
            hi = int(self.maximum) if self.maximum is not None else None
            return v.int_at(where, value, minimum=lo, maximum=hi)
        if t == "choice":
            return v.choice_at(where, value, self.choices)
        if t == "str":
            if not isinstance(value, str):
                raise v.ParameterError(f"{where}: must be a string, got {v._fmt(value)}")
            return value
        if t == "bool":
            if not isinstance(value, bool):
                raise v.ParameterError(f"{where}: must be true or false, got {v._fmt(value)}")
            return value
        if t == "point":
            return v.point_at(where, value)
        if t == "vector":
            return v.vector_at(where, value, n_joints, u, nonnegative=nonneg)
        if t == "list":
            if not isinstance(value, list):
                raise v.ParameterError(
                    f"{where}: must be a list of numbers{f' [{u}]' if u else ''}, "
                    f"got {v._fmt(value)}"
                )
            return v.vector_at(where, value, len(value), u, nonnegative=nonneg)
        if t == "gain":
            return v.gain_at(where, value, n_joints, u)
        # matrix2
        if not isinstance(value, list) or len(value) != 2:
            raise v.ParameterError(
                f"{where}: must be a 2x2 list of lists [{u}], got {v._fmt(value)}"
            )
        return [v.vector_at(f"{where}[{i}]", row, 2, u) for i, row in enumerate(value)]

    def describe(self) -> str:
        """``name [unit]: type, default ...`` in one line."""
        unit = f" [{self.unit}]" if self.unit else ""
        bounds = []
        if self.positive:
            bounds.append("> 0")
        if self.minimum is not None:
            bounds.append(f">= {self.minimum:g}")
        if self.maximum is not None:
            bounds.append(f"<= {self.maximum:g}")
        if self.choices:
            bounds.append("one of " + ", ".join(self.choices))
        if self.required:
            default = "required"
        elif callable(self.default):
            default = f"default {self.default(3)!r} for 3 joints"
        else:
            default = f"default {self.default!r}"
        extra = f"; {', '.join(bounds)}" if bounds else ""
        doc = f" — {self.doc}" if self.doc else ""
        return f"{self.name}{unit}: {self.type}, {default}{extra}{doc}"


T = TypeVar("T")


@dataclass(frozen=True)
class Part(Generic[T]):
    """A registered part: its name, what builds it, and its parameters.

    Attributes
    ----------
    kind : str
        The registry's kind (``"controller"``, ``"task"``, ``"field"``, ``"engine"``).
    name : str
        The name experiment files and the command line use.
    factory : callable
        What :meth:`build` calls with the checked parameters (see each registry).
    params : tuple of Param
        The schema, in the order of the part's table.
    description : str
        One line for listings.
    meta : mapping
        What else the registry's kind records (for example an engine's
        integrators and step costs).
    module : str
        The module that registered it.
    """

    kind: str
    name: str
    factory: Callable[..., T]
    params: tuple[Param, ...] = ()
    description: str = ""
    meta: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    module: str = ""

    @property
    def keys(self) -> tuple[str, ...]:
        """The parameter names."""
        return tuple(p.name for p in self.params)

    def resolve(
        self, where: str, raw: Mapping[str, Any], n_joints: int = 3, *, skip: Sequence[str] = ()
    ) -> dict[str, Any]:
        """Check a part's table: unknown keys raise, defaults filled, values canonical.

        Parameters
        ----------
        where : str
            The table's path in the document (``"run.task"``), named by every error.
        raw : mapping
            The table as read.
        n_joints : int
            Joints of the arm (per-joint parameters and defaults need it).
        skip : sequence of str
            Keys of the table that are not parameters (for example ``"kind"``).
        """
        raw = v.table_at(where, raw)
        allowed = (*skip, *self.keys)
        v.unknown_keys(where, raw, allowed, f" for {self.kind} {self.name!r}")
        out: dict[str, Any] = {}
        for p in self.params:
            w = f"{where}.{p.name}"
            if p.name in raw:
                out[p.name] = p.check(w, raw[p.name], n_joints)
            elif p.required:
                unit = f" [{p.unit}]" if p.unit else ""
                raise v.ParameterError(
                    f"{w}: missing; {self.kind} {self.name!r} needs {p.name}{unit}"
                )
            else:
                out[p.name] = p.check(w, p.default_for(n_joints), n_joints)
        return out

    def build(self, *args: Any, **kwargs: Any) -> T:
        """Call the part's factory."""
        return self.factory(*args, **kwargs)

    def summary(self, params: Mapping[str, Any]) -> str:
        """A short phrase for a table of this part: its ``summary`` (meta) or its values.

        A part may register ``summary=callable(params) -> str``; otherwise the
        phrase is the name and every parameter with its unit.
        """
        fn = self.meta.get("summary")
        if fn is not None:
            return fn(params)
        units = {p.name: p.unit for p in self.params}
        parts = []
        for key, value in params.items():
            if key == "kind":
                continue
            shown = f"{value:g}" if isinstance(value, float) else str(value)
            parts.append(f"{key} {shown}" + (f" {units[key]}" if units.get(key) else ""))
        return self.name + (f" ({', '.join(parts)})" if parts else "")

    def describe(self) -> str:
        """The part and its parameters, one per line."""
        head = f"{self.kind} {self.name!r}" + (f": {self.description}" if self.description else "")
        return "\n".join([head, *(f"  {p.describe()}" for p in self.params)])


class Registry(Generic[T]):
    """The parts of one kind, by name.

    Parameters
    ----------
    kind : str
        What the parts are (``"controller"``, ``"task"``, ``"field"``, ``"engine"``).
    """

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._parts: dict[str, Part[T]] = {}
        self._lock = threading.Lock()
        self._listeners: list[Callable[[], None]] = []

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}: {', '.join(self._parts)})"

    def register(
        self,
        name: str,
        factory: Callable[..., T] | None = None,
        *,
        params: Sequence[Param] = (),
        description: str = "",
        replace: bool = False,
        **meta: Any,
    ) -> Any:
        """Register ``factory`` under ``name``; used bare or as a decorator.

        Parameters
        ----------
        name : str
            Letters, digits, ``_`` and ``-``, a letter first.
        factory : callable, optional
            What builds the part; omitted, ``register`` returns a decorator.
        params : sequence of Param
            The parameter schema.
        description : str
            One line for listings.
        replace : bool
            Replace a part of the same name (otherwise that raises).
        **meta
            What this kind of part records besides (see each registry).

        Returns
        -------
        Part, or a decorator that registers and returns its argument.
        """

        def add(obj: Callable[..., T]) -> Part[T]:
            if not isinstance(name, str) or not _NAME.match(name):
                raise v.ParameterError(
                    f"{self.kind} name must be letters, digits, '_' or '-' (a letter first), "
                    f"got {name!r}"
                )
            if not callable(obj):
                raise v.ParameterError(f"the factory of {self.kind} {name!r} must be callable")
            ps = tuple(params)
            for p in ps:
                if not isinstance(p, Param):
                    raise v.ParameterError(
                        f"params of {self.kind} {name!r} must be Param objects, got {p!r}"
                    )
            names = [p.name for p in ps]
            if len(set(names)) != len(names):
                raise v.ParameterError(f"params of {self.kind} {name!r} repeat a name: {names}")
            for p in ps:  # a default must pass its own checks (for an arm of 3 joints)
                if not p.required:
                    p.check(f"{self.kind} {name!r} default of {p.name}", p.default_for(3), 3)
            part = Part(
                self.kind,
                name,
                obj,
                ps,
                description,
                dict(meta),
                getattr(obj, "__module__", "") or "",
            )
            with self._lock:
                if name in self._parts and not replace and self._parts[name].factory is not obj:
                    raise v.ParameterError(
                        f"{self.kind} {name!r} is registered already (by "
                        f"{self._parts[name].module}); pass replace=True to replace it"
                    )
                self._parts[name] = part
            for fn in self._listeners:
                fn()
            return part

        if factory is not None:
            return add(factory)

        def decorator(obj: Callable[..., T]) -> Callable[..., T]:
            add(obj)
            return obj

        return decorator

    def unregister(self, name: str) -> None:
        """Remove ``name`` (for tests and plugins that clean up)."""
        with self._lock:
            self._parts.pop(name, None)
        for fn in self._listeners:
            fn()

    def on_change(self, fn: Callable[[], None]) -> None:
        """Call ``fn()`` whenever a part is registered or removed (caches listen)."""
        self._listeners.append(fn)

    def names(self) -> tuple[str, ...]:
        """The registered names, in registration order."""
        load_entry_points()
        return tuple(self._parts)

    def __contains__(self, name: object) -> bool:
        if name not in self._parts:
            load_entry_points()
        return name in self._parts

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(self.names())

    def get(self, name: Any, where: str | None = None) -> Part[T]:
        """The part ``name``, or an error naming ``where``, the value and the choices."""
        if isinstance(name, str) and name in self:
            return self._parts[name]
        allowed = self.names()
        hint = v.did_you_mean(name, allowed) if isinstance(name, str) else ""
        at = where or self.kind
        raise UnknownPartError(
            f"{at}: must be one of {list(allowed)} (or a {self.kind} registered by a plugin: "
            f"[plugins] modules in the experiment file, or --plugin), got {v._fmt(name)}{hint}"
        )

    def __getitem__(self, name: str) -> Part[T]:
        return self.get(name)


_ENTRY_POINTS_LOCK = threading.RLock()  # re-entrant: a plugin may ask a registry
_ENTRY_POINTS_STATE: dict[str, Any] = {"done": False, "error": None, "loading": False}


def load_plugins(modules: Sequence[str], where: str = "plugins.modules") -> tuple[str, ...]:
    """Import the modules that register a user's parts; return their names.

    Parameters
    ----------
    modules : sequence of str
        Importable module names (``"mypkg.controllers"``).
    where : str
        Where the names came from, for errors.

    Raises
    ------
    ParameterError
        A name that is not a string, or a module that fails to import: the
        error names the module and what went wrong.
    """
    if isinstance(modules, str) or not isinstance(modules, Sequence):
        raise v.ParameterError(f"{where}: must be a list of module names, got {v._fmt(modules)}")
    done = []
    for i, name in enumerate(modules):
        w = f"{where}[{i}]"
        if (
            not isinstance(name, str)
            or not name
            or not all(part.isidentifier() for part in name.split("."))
        ):
            raise v.ParameterError(f"{w}: must be a module name like 'mypkg.parts', got {name!r}")
        try:
            importlib.import_module(name)
        except Exception as exc:
            raise v.ParameterError(
                f"{w}: plugin module {name!r} failed to load: {type(exc).__name__}: {exc}"
            ) from exc
        done.append(name)
    return tuple(done)


def load_entry_points() -> None:
    """Import, once per process, the modules of the ``tacitarm.parts`` entry points.

    Other threads wait until every entry point is loaded; a plugin that asks a
    registry while it loads sees the parts registered so far. An entry point
    that fails to load is an error that names it, raised again on every later
    call (the registries are incomplete).
    """
    state = _ENTRY_POINTS_STATE
    if state["done"]:
        if state["error"] is not None:
            raise state["error"]
        return
    with _ENTRY_POINTS_LOCK:
        if state["done"] or state["loading"]:
            if state["error"] is not None:
                raise state["error"]
            return
        state["loading"] = True
        try:
            for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
                try:
                    obj = ep.load()
                    if callable(obj) and not isinstance(obj, type):
                        obj()
                except Exception as exc:
                    state["error"] = v.ParameterError(
                        f"entry point {ep.name!r} of group {ENTRY_POINT_GROUP!r} ({ep.value}) "
                        f"failed to load: {type(exc).__name__}: {exc}"
                    )
                    raise state["error"] from exc
        finally:
            state["loading"] = False
            state["done"] = True
