"""Validation of parameters, in one place.

Every parameter dataclass of tacitarm calls these helpers from its
``__post_init__``. Each helper either returns the value in its canonical,
immutable form (a ``float`` or a ``tuple`` of floats) or raises
:class:`ParameterError` naming the field, the value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import re
from collections.abc import Mapping
from typing import Any

import numpy as np


class ParameterError(ValueError):
    """A parameter is out of its allowed range or of the wrong shape.

    The message names the field, the offending value and what is allowed.
    """


class MachineError(ParameterError):
    """A request this machine cannot meet (threads, memory, a library it lacks).

    An error of the environment, not of the run: a sweep never stores it as a
    run's result or class, and stops instead, naming the option.
    """


class TacitarmWarning(UserWarning):
    """Base class of the warnings tacitarm emits (for example a target out of reach)."""


def _fmt(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def real(
    field: str,
    value: Any,
    *,
    positive: bool = False,
    nonnegative: bool = False,
    maximum: float | None = None,
) -> float:
    """Return ``value`` as a finite float or raise :class:`ParameterError`."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f"{field} must be a real number, got {_fmt(value)}")
    out = float(value)
    if not math.isfinite(out):
        raise ParameterError(f"{field} must be finite, got {out!r}")
    if positive and out <= 0.0:
        raise ParameterError(f"{field} must be > 0, got {out!r}")
    if nonnegative and out < 0.0:
        raise ParameterError(f"{field} must be >= 0, got {out!r}")
    if maximum is not None and out > maximum:
        raise ParameterError(f"{field} must be <= {maximum!r}, got {out!r}")
    return out


def integer(field: str, value: Any, *, minimum: int | None = None) -> int:
    """Return ``value`` as an int or raise :class:`ParameterError`."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ParameterError(f"{field} must be an integer, got {_fmt(value)}")
    out = int(value)
    if minimum is not None and out < minimum:
        raise ParameterError(f"{field} must be >= {minimum}, got {out}")
    return out


def vector(
    field: str,
    value: Any,
    *,
    length: int | None = None,
    positive: bool = False,
    nonnegative: bool = False,
) -> tuple[float, ...]:
    """Return ``value`` as a tuple of finite floats of the given length."""
    if isinstance(value, (tuple, list)) and all(type(x) in (float, int) for x in value):
        # fast path for plain numbers (the common case): the same checks without numpy
        out = tuple(float(x) for x in value)
        if (
            (length is None or len(out) == length)
            and all(math.isfinite(x) for x in out)
            and not (positive and any(x <= 0.0 for x in out))
            and not (nonnegative and any(x < 0.0 for x in out))
        ):
            return out
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{field} must be a sequence of numbers, got {_fmt(value)}") from None
    if arr.ndim != 1:
        raise ParameterError(
            f"{field} must be one-dimensional, got shape {arr.shape} from {_fmt(value)}"
        )
    if length is not None and arr.shape[0] != length:
        raise ParameterError(f"{field} must have length {length}, got length {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{field} must be finite, got {_fmt(value)}")
    if positive and np.any(arr <= 0.0):
        raise ParameterError(f"{field} must be > 0 everywhere, got {_fmt(value)}")
    if nonnegative and np.any(arr < 0.0):
        raise ParameterError(f"{field} must be >= 0 everywhere, got {_fmt(value)}")
    return tuple(float(x) for x in arr)


def diagonal(field: str, value: Any, n: int, *, nonnegative: bool = True) -> tuple[float, ...]:
    """Return a diagonal gain as a tuple of ``n`` floats.

    A scalar is a documented shorthand for the same gain on every joint. A
    square matrix is accepted only when it is diagonal.
    """
    if type(value) in (float, int):  # fast path for a plain scalar (the common case)
        x = float(value)
        if math.isfinite(x) and (x >= 0.0 or not nonnegative):
            return (x,) * n
    elif isinstance(value, (tuple, list)) and all(type(x) in (float, int) for x in value):
        # fast path for a plain per-joint list (as a resolved run table holds); a list that
        # fails a check goes the slow way, which words the message
        out = tuple(float(x) for x in value)
        if len(out) == n and all(math.isfinite(x) and (x >= 0.0 or not nonnegative) for x in out):
            return out
    arr = np.asarray(value, dtype=float) if not isinstance(value, str) else None
    if arr is None:
        raise ParameterError(f"{field} must be a number or a sequence, got {_fmt(value)}")
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    elif arr.ndim == 2:
        if arr.shape != (n, n) or np.any(arr - np.diag(np.diag(arr)) != 0.0):
            raise ParameterError(
                f"{field} must be a scalar, a length-{n} diagonal or a diagonal {n}x{n} "
                f"matrix, got {_fmt(value)}"
            )
        arr = np.diag(arr)
    return vector(field, arr, length=n, nonnegative=nonnegative)


def choice(field: str, value: Any, allowed: tuple[str, ...]) -> str:
    """Return ``value`` if it is one of ``allowed`` or raise :class:`ParameterError`."""
    if value not in allowed:
        raise ParameterError(f"{field} must be one of {list(allowed)}, got {_fmt(value)}")
    return str(value)


def array(
    field: str, value: Any, shape: tuple[int | None, ...], *, finite: bool = True
) -> np.ndarray:
    """Return ``value`` as a float array of the given shape (``None`` = any size)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{field} must be numeric, got {_fmt(value)}") from None
    ok = arr.ndim == len(shape) and all(
        s is None or s == a for s, a in zip(shape, arr.shape, strict=False)
    )
    if not ok:
        want = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
        raise ParameterError(f"{field} must have shape {want}, got shape {arr.shape}")
    if finite and not np.all(np.isfinite(arr)):
        raise ParameterError(f"{field} must be finite, got {_fmt(value)}")
    return arr


def from_mapping(cls: type, data: Mapping[str, Any], *, nested: Mapping[str, Any] | None = None):
    """Build the dataclass ``cls`` from ``data``; unknown keys raise.

    Parameters
    ----------
    cls
        A dataclass type.
    data
        Field values by name.
    nested
        For fields that are themselves parameter objects (or tuples of them),
        a callable turning the stored mapping back into that object.
    """
    if not isinstance(data, Mapping):
        raise ParameterError(f"{cls.__name__} expects a mapping, got {_fmt(data)}")
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ParameterError(
            f"{cls.__name__} got unknown key(s) {unknown}; allowed keys are {sorted(names)}"
        )
    kwargs = dict(data)
    for key, build in (nested or {}).items():
        if key in kwargs and kwargs[key] is not None:
            kwargs[key] = build(kwargs[key])
    return cls(**kwargs)


def to_mapping(obj: Any) -> dict[str, Any]:
    """Return the init fields of a parameter dataclass as plain JSON-ready values."""

    def plain(v: Any) -> Any:
        if dataclasses.is_dataclass(v) and not isinstance(v, type):
            return to_mapping(v)
        if isinstance(v, (tuple, list)):
            return [plain(x) for x in v]
        if isinstance(v, np.ndarray):
            return v.tolist()
        return v

    return {f.name: plain(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.init}


def replace_fields(obj: Any, changes: Mapping[str, Any], what: str = "field") -> Any:
    """A validated copy of the frozen dataclass ``obj`` with ``changes``; unknown keys raise."""
    names = {f.name for f in dataclasses.fields(obj)}
    unknown = sorted(set(changes) - names)
    if unknown:
        raise ParameterError(f"unknown {what}(s) {unknown}; allowed are {sorted(names)}")
    return dataclasses.replace(obj, **changes)


# --- values read from documents (TOML tables, dicts) -------------------------------------------
# These name the value by its path in the document (``run.task.p1[0]: must be ...``), the form
# every experiment file, registry schema and plugin error uses.
BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def quote_key(key: str) -> str:
    return key if BARE_KEY.match(key) else json.dumps(key)


def did_you_mean(key: str, allowed: tuple[str, ...] | list[str]) -> str:
    names = [str(a) for a in allowed]
    same = [a for a in names if a.lower() == str(key).lower()]
    close = same or difflib.get_close_matches(str(key), names, n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def unknown_keys(where: str, data: Mapping[str, Any], allowed: tuple[str, ...], note: str = ""):
    """Raise for the first key of ``data`` not in ``allowed``."""
    for key in data:
        if key not in allowed:
            raise ParameterError(
                f"{where}.{quote_key(str(key))}: unknown key{note}; allowed keys are "
                f"{sorted(allowed)}{did_you_mean(key, allowed)}"
            )


def table_at(where: str, value: Any) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ParameterError(f"{where}: must be a table, got {_fmt(value)}")
    for key in value:
        if not isinstance(key, str):
            raise ParameterError(f"{where}: keys must be strings, got {_fmt(key)}")
    return value


def is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def real_at(
    where: str,
    value: Any,
    unit: str = "",
    *,
    positive: bool = False,
    nonnegative: bool = False,
    maximum: float | None = None,
) -> float:
    u = f" [{unit}]" if unit else ""
    if not is_number(value):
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


def int_at(where: str, value: Any, *, minimum: int = 0, maximum: int | None = None) -> int:
    if not isinstance(value, int) or isinstance(value, bool):
        raise ParameterError(f"{where}: must be an integer, got {_fmt(value)}")
    if value < minimum or (maximum is not None and value > maximum):
        top = "" if maximum is None else f" and <= {maximum}"
        raise ParameterError(f"{where}: must be >= {minimum}{top}, got {value}")
    return int(value)


def choice_at(where: str, value: Any, allowed: tuple[str, ...]) -> str:
    if not isinstance(value, str) or value not in allowed:
        hint = did_you_mean(value, allowed) if isinstance(value, str) else ""
        raise ParameterError(f"{where}: must be one of {list(allowed)}, got {_fmt(value)}{hint}")
    return value


def vector_at(
    where: str, value: Any, n: int, unit: str = "", *, nonnegative: bool = False
) -> list[float]:
    if not isinstance(value, list) or len(value) != n:
        raise ParameterError(
            f"{where}: must be a list of {n} numbers{f' [{unit}]' if unit else ''}, "
            f"got {_fmt(value)}"
        )
    return [
        real_at(f"{where}[{i}]", x, unit, nonnegative=nonnegative) for i, x in enumerate(value)
    ]


def gain_at(where: str, value: Any, n: int, unit: str) -> float | list[float]:
    """A diagonal gain: a number (every joint) or one value per joint, >= 0."""
    if isinstance(value, list):
        return vector_at(where, value, n, unit, nonnegative=True)
    if not is_number(value):
        raise ParameterError(
            f"{where}: must be a number or a list of {n} numbers (one per joint) [{unit}], "
            f"got {_fmt(value)}"
        )
    return real_at(where, value, unit, nonnegative=True)


def point_at(where: str, value: Any) -> list[float]:
    return vector_at(where, value, 2, "m")


# --- whole numbers of steps -------------------------------------------------------------------
#: Relative tolerance within which ``span / dt`` counts as a whole number of steps: far above
#: the rounding of a product of two doubles (about 1e-16 relative), far below any step a
#: user means (a step off by a part in a billion is not a different step).
WHOLE_STEPS_RTOL = 1e-9


def whole_steps(span: float, dt: float, *, minimum: int = 1) -> int | None:
    """``span / dt`` as an int when it is a whole number of at least ``minimum``, else ``None``.

    The one rule of tacitarm for "a whole number of steps" (of a duration, a
    cycle, a trial, a delay): ``round(span / dt)`` steps whose length differs
    from ``span`` by at most :data:`WHOLE_STEPS_RTOL` of ``max(span, dt)``.
    Callers raise their own message naming their field.

    Parameters
    ----------
    span : float
        The time to cut into steps [s], >= 0.
    dt : float
        The step [s], > 0.
    minimum : int
        The fewest steps allowed.
    """
    steps = round(span / dt)
    if steps < minimum or abs(steps * dt - span) > WHOLE_STEPS_RTOL * max(span, dt):
        return None
    return int(steps)
