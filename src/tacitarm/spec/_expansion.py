"""An experiment's runs, counted from its sweep and resolved on first use: ``_Expansion``.

Part of :mod:`tacitarm.spec.experiment` (which re-exports its public names):
what :func:`~tacitarm.spec.load_experiment` read, from which an
:class:`~tacitarm.spec.Experiment` counts its runs and their cost without
resolving them, and resolves and digests them once, when first asked.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from typing import Any

from tacitarm._validation import ParameterError
from tacitarm.spec.run import _canonical, _dump, _sweep_path
from tacitarm.spec.sweep import (
    _apply,
    _check_value,
    _point_text,
    _points,
    _samples,
)

# --- the runs, expanded on first use ----------------------------------------------------------
#: Keys of [run] that a run's cost (:meth:`Experiment.total_steps`) depends on: its resolved
#: duration, step, engine, engine options (ODE's quick stepper costs more a step) and
#: integrator come from these alone (a task sets the default duration: a centre-out task
#: runs all its trials).
COST_KEYS = ("duration_s", "dt_s", "engine", "engine_options", "integrator", "task")
#: One run's cost: ``(duration [s], dt [s], (engine, integrator, engine options or None),
#: runs)``; the middle is what :func:`tacitarm.spec.cost.step_cost_factor` takes.
Cost = tuple[float, float, tuple[str, str, dict[str, Any] | None], int]


def _kind(s: dict[str, Any]) -> tuple[str, str, dict[str, Any] | None]:
    """``(engine, integrator, engine options)`` of a resolved run table: its step's cost."""
    return (s["engine"], s["integrator"], s.get("engine_options"))


#: Swept values ``load_experiment(expand=False)`` checks on their own, at most; the run
#: tables, resolved on first use, check every one. Each check resolves a run table
#: (about 1 ms here), so that a dry run of a sweep of 10^6 values stays within seconds.
VALUE_CHECKS = 1000
#: Distinct values of the cost keys up to which the cost of an unexpanded sweep is
#: computed from its grid (one run table resolved each); beyond, every run is resolved.
COST_POINTS = 1000


def _spread(n: int, k: int) -> list[int]:
    """``min(n, k)`` indices of ``range(n)`` spread evenly, the first and the last included."""
    if n <= k:
        return list(range(n))
    return sorted({round(i * (n - 1) / (k - 1)) for i in range(k)})


class _Expansion:
    """An experiment's runs: counted from its sweep, resolved and digested on first use.

    Holds what :func:`load_experiment` read (the raw ``[run]`` table, the
    resolved base run, the swept keys' paths, values and samples). The
    run tables, the sweep's points and the digest are made by :meth:`expand`,
    once; the run count and the costs need none of them.
    """

    def __init__(
        self,
        raw: dict[str, Any],
        base: dict[str, Any],
        grid: dict[str, list[Any]],
        sample: dict[str, Any] | None,
        paths: dict[str, list[str | int]],
        checked: dict[str, list[int]],
    ) -> None:
        self.raw = raw
        self.base = base
        self.grid = grid
        self.sample = sample
        self.paths = paths
        self.checked = checked  # per grid key: the indices of the values checked on their own
        self.cols = list(grid) + (list(sample["ranges"]) if sample else [])
        self.n_runs = math.prod(len(x) for x in grid.values()) * (sample["n"] if sample else 1)
        self.unchecked = sum(len(grid[k]) - len(checked[k]) for k in grid)
        self.specs: tuple[str, ...] | None = None
        self.points: tuple[tuple[Any, ...], ...] = ()
        self.digest = ""
        self._costs: list[Cost] | None = None

    def check_values(self, limit: int | None) -> None:
        """Check the swept values on their own: all, or about ``limit`` spread over the keys."""
        total = sum(len(v) for v in self.grid.values())
        for key, values in self.grid.items():
            share = len(values) if limit is None else max(2, limit * len(values) // total)
            done = set(self.checked[key])
            for i in _spread(len(values), share):
                if i not in done:
                    _check_value(self.raw, self.paths[key], values[i], _sweep_path(key, i))
                    self.checked[key].append(i)
        self.unchecked = sum(len(self.grid[k]) - len(self.checked[k]) for k in self.grid)

    def expand(self) -> tuple[tuple[str, ...], tuple[tuple[Any, ...], ...], str]:
        """Every run table resolved and checked, the points and the digest (made once)."""
        if self.specs is None:
            if self.unchecked:
                self.check_values(None)
            points = _points(self.grid, self.sample)
            specs: list[str] = []
            for i, point in enumerate(points):
                changes = [(self.paths[k], x) for k, x in zip(self.cols, point, strict=True)]
                where = (
                    "run"
                    if not self.cols
                    else f"run {i} of the sweep ({_point_text(self.cols, point)}): run"
                )
                specs.append(_dump(_apply(self.raw, changes, where)))
            sweep = {"grid": self.grid, "sample": self.sample}
            self.digest = hashlib.sha256(
                _canonical(
                    {"run": self.base, "sweep": sweep, "specs": [json.loads(s) for s in specs]}
                ).encode()
            ).hexdigest()
            self.points = tuple(tuple(p) for p in points)
            self.specs = tuple(specs)
            self._costs = None
        return self.specs, self.points, self.digest

    def costs(self) -> list[Cost]:
        """``(duration [s], dt [s], (engine, integrator, options), runs)`` over the run costs."""
        if self._costs is None:
            self._costs = self._grid_costs() if self.specs is None else None
            if self._costs is None:
                specs = [json.loads(s) for s in self.expand()[0]]
                self._costs = [(s["duration_s"], s["dt_s"], _kind(s), 1) for s in specs]
        return self._costs

    def _grid_costs(self) -> list[Cost] | None:
        """The costs from the cost keys' values alone; ``None`` where that is not possible."""
        heads = set(COST_KEYS)
        if "duration_s" in self.raw or any(self.paths[k][0] == "duration_s" for k in self.cols):
            heads.discard("task")  # a given duration: the task sets none
        axes = [k for k in self.grid if self.paths[k][0] in heads]
        sampled = self.sample is not None and any(
            self.paths[k][0] in heads for k in self.sample["ranges"]
        )
        sizes = [len(self.grid[k]) for k in axes] + ([self.sample["n"]] if sampled else [])
        points = math.prod(sizes)
        if points > COST_POINTS:
            return None
        samples = []
        if sampled:
            assert self.sample is not None
            keys = list(self.sample["ranges"])
            samples = [list(zip(keys, row, strict=True)) for row in _samples(self.sample)]
        per_point = self.n_runs // points
        out = []
        for combo in itertools.product(*(self.grid[k] for k in axes)):
            for extra in samples or [[]]:
                changes = [(self.paths[k], x) for k, x in zip(axes, combo, strict=True)]
                changes += [(self.paths[k], x) for k, x in extra]
                try:
                    s = _apply(self.raw, changes, "run")
                except ParameterError:
                    return None  # the full expansion names the run that fails
                out.append((s["duration_s"], s["dt_s"], _kind(s), per_point))
        return out
