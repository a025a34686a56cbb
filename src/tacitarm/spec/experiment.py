"""An experiment file read and checked: :class:`Experiment` and :func:`load_experiment`."""

from __future__ import annotations

import hashlib
import json
import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tacitarm._registry import load_plugins
from tacitarm._validation import ParameterError, _fmt
from tacitarm._validation import int_at as _int
from tacitarm._validation import quote_key as _quote
from tacitarm._validation import table_at as _table
from tacitarm._validation import unknown_keys as _unknown
from tacitarm.spec.cost import (
    FIXED_OVERHEAD_S,
    RUN_OVERHEAD_S,
    STEP_COST_S,
    step_cost_factor,
)
from tacitarm.spec.run import _canonical, _dump, _sweep_path, build_run, resolve_run
from tacitarm.spec.sweep import (
    MAX_RUNS,
    _apply,
    _check_path,
    _check_real_target,
    _check_value,
    _expand_values,
    _flatten_sweep,
    _parse_sample,
    _point_text,
    _points,
)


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
