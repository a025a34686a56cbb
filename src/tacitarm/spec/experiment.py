"""An experiment file read and checked: :class:`Experiment` and :func:`load_experiment`."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tacitarm._validation import ParameterError, _fmt
from tacitarm._validation import int_at as _int
from tacitarm._validation import quote_key as _quote
from tacitarm._validation import table_at as _table
from tacitarm._validation import unknown_keys as _unknown
from tacitarm.spec._expansion import COST_KEYS as COST_KEYS
from tacitarm.spec._expansion import COST_POINTS as COST_POINTS
from tacitarm.spec._expansion import VALUE_CHECKS, _Expansion
from tacitarm.spec._experiment_file import (
    _TOP_KEYS,
    _check_depth,
    _document,
    _load_file_plugins,
    _read,
)
from tacitarm.spec._experiment_file import MAX_DEPTH as MAX_DEPTH
from tacitarm.spec.cost import (
    FIXED_OVERHEAD_S,
    RUN_OVERHEAD_S,
    STEP_COST_S,
    step_cost_factor,
)
from tacitarm.spec.run import _dump, _sweep_path, build_run, resolve_run
from tacitarm.spec.sweep import (
    MAX_RUNS,
    _check_path,
    _check_real_target,
    _check_value,
    _expand_values,
    _flatten_sweep,
    _parse_sample,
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
    _runs: _Expansion | None = field(default=None, repr=False, compare=False)
    _document: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    def __len__(self) -> int:
        return self.n_runs

    @property
    def _x(self) -> _Expansion:
        if self._runs is None:
            raise ParameterError("an Experiment is made by load_experiment, not by its fields")
        return self._runs

    @property
    def _specs(self) -> tuple[str, ...]:
        return self._x.expand()[0]

    @property
    def expanded(self) -> bool:
        """Whether every run table is resolved and checked (``load_experiment(expand=True)``)."""
        return self._x.specs is not None

    @property
    def unchecked_values(self) -> int:
        """Swept values not yet checked on their own (0 once :attr:`expanded`).

        ``load_experiment(expand=False)`` checks at most :data:`VALUE_CHECKS`
        values, spread evenly over each swept key's list; the rest are checked,
        with every run, on first use of the run tables.
        """
        return 0 if self.expanded else self._x.unchecked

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
        """Number of runs (from the sweep's grid and samples; no run table is resolved)."""
        return self._x.n_runs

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
        return dict(zip(self.swept_columns(), self._x.expand()[1][i], strict=True))

    def digest(self) -> str:
        """SHA-256 (hex) of the canonical JSON of the resolved run and the expanded sweep.

        Formatting, comments, key order and defaults written out or left out
        do not change it; any change of a run does. It is computed from every
        resolved run table (for an experiment loaded with ``expand=False``, on
        the first call).
        """
        return self._x.expand()[2]

    def runs(self) -> list[Any]:
        """A :class:`tacitarm.Run` per run (:func:`build_run` of each spec)."""
        return [build_run(s) for s in self.specs()]

    def durations(self) -> list[float]:
        """The distinct run lengths [s], sorted (from the sweep's grid where not expanded)."""
        return sorted({d for d, _, _, _ in self._x.costs()})

    def total_steps(self) -> int:
        """Arm steps over all runs.

        Computed from the run tables where they are resolved, else from the
        sweep's grid: one run table is resolved per distinct value of the keys
        a run's cost depends on (:data:`COST_KEYS`), each counted for the runs
        that share it.
        """
        return sum(round(d / dt) * k for d, dt, _, k in self._x.costs())

    def estimated_seconds(self, threads: int | None = None) -> float:
        """Wall time the runs take on ``threads`` threads [s], from measured costs.

        Each arm step costs :data:`STEP_COST_S` (76 ns, native engine,
        semi-implicit Euler, per-cycle records, measured on a 2-core machine;
        times :func:`step_cost_factor` of each run's engine, integrator and
        engine options: RK4, MuJoCo, ODE and its quick stepper) and each run
        :data:`RUN_OVERHEAD_S` (0.25 ms: building, tables, classification,
        store) besides, and the sweep :data:`FIXED_OVERHEAD_S` (0.5 s); the
        runs share the threads. Neither the start of the process (about 1 s)
        nor a first compile of a new kind of run (up to a minute, then cached
        on disk) is included. Runs whose cost depends on their course (an arm
        flung out of reach, a diverging run stopped early) make the true time
        differ: the load-by-direction atlas took a fifth to a third longer than
        estimated. Like :meth:`total_steps`, it needs no resolved run table.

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
        for duration, dt, kind, count in self._x.costs():
            c = step_cost_factor(*kind) * STEP_COST_S * round(duration / dt)
            total += c * count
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


def load_experiment(
    source: str | os.PathLike[str] | Mapping[str, Any], *, expand: bool = True
) -> Experiment:
    """Read and check an experiment file.

    Parameters
    ----------
    source : str, path-like or mapping
        A path (a :class:`~pathlib.Path`, or a one-line string ending in
        ``.toml``), the TOML text itself, or the mapping ``tomllib`` would give.
        A file must be a regular UTF-8 file (a byte-order mark is dropped); a
        folder, a fifo or a device is refused, naming what it is.
    expand : bool
        Resolve and check every run now (default), and compute the digest.
        With ``False``, only the file, its base run and the swept values are
        checked (each value of each swept key, or :data:`VALUE_CHECKS` of
        them spread evenly where there are more:
        :attr:`Experiment.unchecked_values`); every run table is resolved and
        checked, and the digest computed, on the first call of
        :meth:`~Experiment.specs`, :meth:`~Experiment.spec`,
        :meth:`~Experiment.runs`, :meth:`~Experiment.swept_values` or
        :meth:`~Experiment.digest`, which then raises what ``expand=True``
        raises here. :attr:`~Experiment.n_runs`,
        :meth:`~Experiment.durations`, :meth:`~Experiment.total_steps` and
        :meth:`~Experiment.estimated_seconds` need no run table (what a dry
        run of a large sweep prints).

    Returns
    -------
    Experiment

    Raises
    ------
    ParameterError
        For any mistake, naming the key path, the value and what is allowed.
    """
    data, path = _read(source)
    _check_depth(data, path or "experiment")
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
    runs = _Expansion(raw, base, grid, sample, paths, {k: [] for k in grid})
    # each value on its own, so that a message names its place in the file
    runs.check_values(None if expand else VALUE_CHECKS)
    if sample is not None:
        for key, (lo, hi) in sample["ranges"].items():
            w = f"sweep.sample.ranges.{_quote(key)}"
            _check_real_target(base, paths[key], w)
            for x in (lo, hi):
                _check_value(raw, paths[key], x, w)
    if expand:
        runs.expand()
    return Experiment(
        name=name,
        run=base,
        sweep={"grid": grid, "sample": sample},
        description=description,
        source=path,
        _runs=runs,
        _document=_document(name, description, raw, data.get("sweep"), plugins),
        plugins=plugins,
    )
