"""The ``[sweep]`` table of an experiment file: values, sampled ranges and their paths."""

from __future__ import annotations

import itertools
import json
import math
import re
from collections.abc import Mapping
from typing import Any

import numpy as np

from tacitarm._validation import ParameterError, _fmt
from tacitarm._validation import choice_at as _choice
from tacitarm._validation import did_you_mean as _did_you_mean
from tacitarm._validation import int_at as _int
from tacitarm._validation import is_number as _is_number
from tacitarm._validation import quote_key as _quote
from tacitarm._validation import real_at as _real
from tacitarm._validation import table_at as _table
from tacitarm._validation import unknown_keys as _unknown
from tacitarm.controllers import CONTROLLERS
from tacitarm.engines import ENGINES
from tacitarm.engines.fields import FIELDS
from tacitarm.spec._arm import _MISSING, _SEGMENT_KEYS
from tacitarm.spec.run import (
    RUN_KEYS,
    _canonical,
    _sweep_path,
    resolve_run,
)
from tacitarm.tasks import TASKS

_SPEC_KEYS = ("linspace", "geomspace", "logspace", "range", "values")
_SIG = 12  # significant digits of generated sweep values

#: The most runs one experiment may expand to.
MAX_RUNS = 1_000_000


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
        # Python floats (tolist) format faster than numpy's; the values are the same
        return [float(f"{x:.{_SIG}g}") for x in out.tolist()]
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
    # the keys of every registered part; the run's own part (its controller, task kind,
    # field kind or engine) checks its keys when the run table is resolved
    sub: dict[str, tuple[str, ...]] = {
        head: tuple(dict.fromkeys(itertools.chain(*(reg.get(n).keys for n in reg.names()))))
        for head, reg in (
            ("gains", CONTROLLERS),
            ("task", TASKS),
            ("field", FIELDS),
            ("engine_options", ENGINES),
        )
    }
    sub["task"] = ("kind", *sub["task"])
    sub["field"] = ("kind", *sub["field"])
    if head in sub:
        if not rest:
            keys = [k for k in sub[head] if k != "kind"]
            example = "k" if head == "gains" else keys[0] if keys else "KEY"
            raise ParameterError(
                f'{where}: run.{head} is a table; sweep its keys (for example "{head}.{example}")'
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
