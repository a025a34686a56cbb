"""Why our energies differ from the paper's: global sensitivity of Table 1 to unstated parameters.

The paper states the arm's segment lengths, masses and inertias (section 2.4)
but not the centres of mass, any joint damping or armature, nor how the hand
load is attached. With De Leva's centres of mass, no damping, no armature and
a point load our errors at 70 s match Table 1 within 5 % while our energies
differ by 6 to 27 %. This module varies those unstated parameters over
physically plausible ranges (:func:`parameter_space`), reruns the six runs of
Table 1 for every sampled setting, and measures how much each parameter
moves each cell (Sobol indices from Saltelli sampling, or Morris elementary
effects), and whether any sampled setting brings every cell within tolerance
of the paper's.

The parameter space
-------------------
``com_<segment>``
    Centre of mass over segment length [-], within 20 % of De Leva's male
    ratio (0.5772, 0.4574, 0.7900 for upper arm, forearm, hand).
``inertia_scale``
    Factor [-] on every segment's inertia about its centre of mass, 0.8-1.2
    (the paper's inertias are De Leva's radii of gyration for one subject; a
    20 % spread covers other subjects and the transverse column).
``load_radius``
    Radius [m] of the hand load taken as a solid sphere centred at the tip,
    0 (a point load) to 0.05 m; its own inertia is ``0.4 m r^2``, scaled by
    0.3 like the load (at 0.5 kg: up to 1.5e-4 kg m^2 simulated). No effect
    at 0 kg.
``damping`` (or ``damping_<joint>`` with ``per_joint=True``)
    Joint viscous damping [N m s/rad], 0-0.05, on the simulated arm (not
    scaled by 0.3). One value shared by the three joints by default: the
    paper states none, and a shared value keeps the Sobol design at 9 runs
    of Table 1 per base sample instead of 13.
``armature`` (or ``armature_<joint>``)
    Joint armature [kg m^2] before the 30 % scaling, 0 to 1e-3 (simulated
    0 to 3e-4). Human joints have no rotor; an armature stands for inertia
    a rigid-body model leaves out (soft tissue, the ODE solver's
    regularisation). 1e-3 kg m^2 is 8 % of the upper arm's inertia and about
    the hand's own (1.3e-3), a generous upper bound.

Cells
-----
At each time of ``times`` (70 s; optionally also 10 s), for PD, tacit and
high-gain PD at 0 and 0.5 kg: the endpoint RMS error [m] and the energy [J]
of one cycle, plus tacit's FF and FB energies. The *criterion cells* are the
errors (tolerance 5 %) and the total energies (tolerance 10 %); FF and FB are
reported and analysed but not part of the criterion (the paper's FF and FB
do not add up to its total).

Diverged and unsettled runs
---------------------------
Every run is kept and flagged: ``diverged`` (the engine stopped it),
``unsettled`` (at the last cycle the error or energy still changes by more
than ``settle_tol`` from the cycle before). A flagged run gives NaN to its
own cells for the indices: for Sobol, each Saltelli block (one base sample
and its ``D + 1`` radial points) in which that run is flagged is left out of
that run's cells' indices; for Morris, each trajectory in which it is
flagged. The counts left out are reported per cell. The search for the best
setting considers only samples with no flagged run.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tacitarm import _validation as v
from tacitarm._report import Report
from tacitarm._validation import ParameterError
from tacitarm.experiments._sensitivity_runs import (
    CHUNK_SAMPLES,
    DEFAULT_SAMPLES,
    METHODS,
    MORRIS_LEVELS,
    SETTLE_TOL,
    Cell,
    Parameter,
    _check_times,
    arm_for,
    arm_table,
    cells_for,
    evaluate,
    nominal_values,
    parameter_space,
    spec_for,
)
from tacitarm.paper import CONTROLLER_NAMES, PAPER_DURATION, PAPER_LOADS

__all__ = [
    "CHUNK_SAMPLES",
    "DEFAULT_SAMPLES",
    "METHODS",
    "Cell",
    "Parameter",
    "SensitivityResult",
    "arm_for",
    "arm_table",
    "cells_for",
    "evaluate",
    "nominal_values",
    "parameter_space",
    "sensitivity",
    "spec_for",
]


@dataclass(frozen=True)
class SensitivityResult(Report):
    """A global sensitivity analysis of Table 1 to its unstated parameters.

    Attributes
    ----------
    method : str
        ``"sobol"`` or ``"morris"``.
    samples : int
        Base samples (Sobol) or trajectories (Morris).
    seed : int
    settings : dict
        ``duration_s``, ``times_s``, ``per_joint``, ``settle_tol``, ``threads``,
        ``elapsed_s``, ``runs``.
    parameters : tuple of Parameter
    cells : tuple of Cell
    X : ndarray, shape (S, D)
        Every sampled setting.
    Y : ndarray, shape (S, C)
        Its cells.
    flags : ndarray of str, shape (S, 6)
        Per setting and run (0 kg PD, tacit, HG; 0.5 kg PD, tacit, HG).
    nominal : ndarray, shape (C,)
        The cells at :func:`nominal_values` (our Table 1).
    indices : dict
        Cell key -> parameter name -> index name -> value: ``S1``,
        ``S1_conf``, ``ST``, ``ST_conf`` (Sobol) or ``mu``, ``mu_star``,
        ``mu_star_conf``, ``sigma`` (Morris), plus ``rank_corr`` (Spearman's
        correlation of the parameter with the cell over the kept samples,
        for the direction).
    excluded : dict
        Cell key -> number of Saltelli blocks or Morris trajectories left out.
    best : int or None
        Row of the best kept setting: the smallest largest tolerance-normalised
        deviation ``max_c |y_c / paper_c - 1| / tol_c`` over the criterion cells.
    """

    method: str
    samples: int
    seed: int
    settings: dict[str, Any]
    parameters: tuple[Parameter, ...]
    cells: tuple[Cell, ...]
    X: np.ndarray
    Y: np.ndarray
    flags: np.ndarray
    nominal: np.ndarray
    indices: dict[str, dict[str, dict[str, float]]]
    excluded: dict[str, int]
    best: int | None

    # --- derived ----------------------------------------------------------------------
    @property
    def criterion(self) -> np.ndarray:
        """Mask of the criterion cells, shape (C,)."""
        return np.array([c.tolerance is not None for c in self.cells])

    @property
    def kept(self) -> np.ndarray:
        """Samples with no flagged run, shape (S,)."""
        return np.all(self.flags == "ok", axis=1)

    def scores(self, Y: np.ndarray | None = None) -> np.ndarray:
        """The criterion per sample: largest ``|y / paper - 1| / tol`` over criterion cells."""
        Y = self.Y if Y is None else np.atleast_2d(Y)
        mask = self.criterion
        ref = np.array([c.paper for c in self.cells])[mask]
        tol = np.array([c.tolerance for c in self.cells if c.tolerance is not None])
        with np.errstate(invalid="ignore"):
            dev = np.abs(Y[:, mask] / ref - 1.0) / tol
        return np.where(np.any(np.isnan(dev), axis=1), np.inf, np.nanmax(dev, axis=1))

    @property
    def closes_gap(self) -> bool:
        """Whether the best setting has every criterion cell within tolerance."""
        return self.best is not None and bool(self.scores()[self.best] <= 1.0)

    def best_values(self) -> dict[str, float] | None:
        """The best setting, parameter -> value."""
        if self.best is None:
            return None
        return {p.name: float(x) for p, x in zip(self.parameters, self.X[self.best], strict=True)}

    def dominant(self, cell: Cell) -> tuple[str, float]:
        """The parameter that moves ``cell`` most (largest ST or mu*), and that index."""
        idx = self.indices[cell.key]
        key = "ST" if self.method == "sobol" else "mu_star"
        vals = {n: d[key] for n, d in idx.items() if not math.isnan(d[key])}
        if not vals:
            return "-", math.nan
        name = max(vals, key=vals.get)
        return name, vals[name]

    def ranges(self) -> np.ndarray:
        """Per cell, (min, max) over the kept samples, shape (C, 2)."""
        Yk = self.Y[self.kept]
        if Yk.shape[0] == 0:
            return np.full((len(self.cells), 2), np.nan)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return np.stack([np.nanmin(Yk, axis=0), np.nanmax(Yk, axis=0)], axis=1)

    # --- output -----------------------------------------------------------------------
    def summary(self) -> dict[str, Any]:
        """Everything but the samples, as plain data (the JSON body)."""
        rng = self.ranges()
        best = self.best
        flags, counts = np.unique(self.flags.astype(str), return_counts=True)
        cells = []
        for j, c in enumerate(self.cells):
            row = {
                "key": c.key,
                "load_kg": c.load_kg,
                "time_s": c.time_s,
                "controller": c.controller,
                "quantity": c.quantity,
                "paper": c.paper,
                "tolerance": c.tolerance,
                "nominal": _num(self.nominal[j]),
                "min": _num(rng[j, 0]),
                "max": _num(rng[j, 1]),
                "paper_in_range": bool(rng[j, 0] <= c.paper <= rng[j, 1]),
                "best": None if best is None else _num(self.Y[best, j]),
                "excluded": self.excluded[c.key],
                "dominant": self.dominant(c)[0],
                "indices": {
                    p: {k: _num(x) for k, x in d.items()} for p, d in self.indices[c.key].items()
                },
            }
            cells.append(row)
        sc = self.scores()
        return {
            "method": self.method,
            "samples": self.samples,
            "seed": self.seed,
            "settings": dict(self.settings),
            "parameters": [p.__dict__ for p in self.parameters],
            "evaluations": int(self.X.shape[0]),
            "run_flags": {str(f): int(n) for f, n in zip(flags, counts, strict=True)},
            "samples_kept": int(self.kept.sum()),
            "criterion": "largest over the error and total-energy cells of "
            "|ours / paper - 1| / tolerance (errors 5 %, energies 10 %); <= 1 closes the gap",
            "nominal_score": _num(float(self.scores(self.nominal[None, :])[0])),
            "best": None
            if best is None
            else {
                "sample": int(best),
                "values": self.best_values(),
                "score": _num(float(sc[best])),
                "closes_gap": self.closes_gap,
            },
            "cells": cells,
        }

    def document(self) -> dict[str, Any]:
        """The summary: what :func:`tacitarm.reporting.to_json` writes (NaN as null)."""
        return self.summary()

    def records(self) -> list[dict[str, Any]]:
        """One row per sampled setting: its values, run flags, criterion score and cells.

        Parameter values in their units (see :attr:`parameters`), the six runs'
        flags, the criterion score and the cells' values (``None`` where not
        finite): what :func:`tacitarm.reporting.to_csv` writes.
        """
        runs = [f"flag_{c}_{ld:g}kg" for ld in PAPER_LOADS for c in CONTROLLER_NAMES]
        sc = self.scores()
        out = []
        for s in range(self.X.shape[0]):
            row: dict[str, Any] = {"sample": s}
            row |= {p.name: float(x) for p, x in zip(self.parameters, self.X[s], strict=True)}
            row |= {k: str(f) for k, f in zip(runs, self.flags[s], strict=True)}
            row["score"] = _num(sc[s])
            row |= {
                c.key.replace(" ", "_"): _num(y)
                for c, y in zip(self.cells, self.Y[s], strict=True)
            }
            out.append(row)
        return out


def _num(x: float) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _rank_corr(x: np.ndarray, y: np.ndarray) -> float:
    ok = np.isfinite(y)
    x, y = x[ok], y[ok]
    if x.size < 3 or np.ptp(x) == 0.0 or np.ptp(y) == 0.0:
        return math.nan
    rx = np.argsort(np.argsort(x)).astype(float)
    ry = np.argsort(np.argsort(y)).astype(float)
    return float(np.corrcoef(rx, ry)[0, 1])


def _problem(space: Sequence[Parameter]) -> dict[str, Any]:
    return {
        "num_vars": len(space),
        "names": [p.name for p in space],
        "bounds": [[p.low, p.high] for p in space],
    }


def _sample(method: str, problem: dict, n: int, seed: int) -> np.ndarray:
    if method == "sobol":
        from SALib.sample import sobol as sampler

        return sampler.sample(problem, n, calc_second_order=False, seed=seed)
    from SALib.sample import morris as sampler

    return sampler.sample(problem, n, num_levels=MORRIS_LEVELS, seed=seed)


def _analyse(
    method: str,
    problem: dict,
    X: np.ndarray,
    Y: np.ndarray,
    bad: np.ndarray,
    seed: int,
) -> tuple[dict[str, dict[str, float]], int]:
    """Indices of one cell; ``bad`` marks evaluations to leave out (whole blocks)."""
    D = problem["num_vars"]
    size = D + 2 if method == "sobol" else D + 1
    blocks = bad.reshape(-1, size).any(axis=1) | ~np.isfinite(Y).reshape(-1, size).all(axis=1)
    keep = np.repeat(~blocks, size)
    names = problem["names"]
    nan = dict.fromkeys(names, math.nan)
    n_keep = int((~blocks).sum())
    Yk = Y[keep]
    out: dict[str, dict[str, float]]
    if n_keep < 2 or np.ptp(Yk) == 0.0:
        keys = ("S1", "S1_conf", "ST", "ST_conf") if method == "sobol" else (
            "mu", "mu_star", "mu_star_conf", "sigma")  # fmt: skip
        res = {k: nan for k in keys}
        if n_keep >= 2:  # the cell does not move at all
            res = {k: dict.fromkeys(names, 0.0) for k in keys}
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if method == "sobol":
                from SALib.analyze import sobol as analyser

                si = analyser.analyze(problem, Yk, calc_second_order=False, seed=seed)
                keys = ("S1", "S1_conf", "ST", "ST_conf")
            else:
                from SALib.analyze import morris as analyser

                si = analyser.analyze(problem, X[keep], Yk, num_levels=MORRIS_LEVELS, seed=seed)
                keys = ("mu", "mu_star", "mu_star_conf", "sigma")
        res = {k: {n: float(x) for n, x in zip(names, si[k], strict=True)} for k in keys}
    out = {}
    for i, n in enumerate(names):
        out[n] = {k: res[k][n] for k in res}
        out[n]["rank_corr"] = _rank_corr(X[keep, i], Yk)
    return out, int(blocks.sum())


def sensitivity(
    samples: int | None = None,
    method: str = "sobol",
    seed: int = 0,
    threads: int | None = None,
    progress: Callable[[str], None] | None = None,
    *,
    times: Sequence[float] = (PAPER_DURATION,),
    duration: float = PAPER_DURATION,
    per_joint: bool = False,
    settle_tol: float | None = SETTLE_TOL,
) -> SensitivityResult:
    """Global sensitivity of Table 1's cells to the paper's unstated parameters.

    Parameters
    ----------
    samples : int, optional
        Sobol: base samples N, a power of 2 (settings run: ``N (D + 2)``);
        Morris: trajectories (settings run: ``N (D + 1)``). Default
        :data:`DEFAULT_SAMPLES` (256 for Sobol, about two minutes here; 64
        for Morris).
    method : {"sobol", "morris"}
        Saltelli sampling with Sobol indices (S1, ST), or Morris elementary
        effects (mu*, sigma), the cheaper screening.
    seed : int
        Seed of the sample and of the bootstrap confidence intervals, >= 0.
    threads : int, optional
        numba threads (default: all cores).
    progress : callable, optional
        Called with a short message before each chunk of runs.
    times : sequence of float
        Table 1 times [s] whose cells are analysed (default: 70 s; e.g.
        ``(10.0, 70.0)`` adds the 10 s rows at no extra cost).
    duration : float
        Length of every run [s]; the paper's 70 s, shorter only for quick
        checks (``times`` must then be <= it).
    per_joint : bool
        Damping and armature per joint instead of one shared value each.
    settle_tol : float or None
        See :func:`evaluate`.

    Returns
    -------
    SensitivityResult
    """
    method = v.choice("method", method, METHODS)
    if samples is None:
        samples = DEFAULT_SAMPLES[method]
    n = v.integer("samples", samples, minimum=2)
    if method == "sobol" and n & (n - 1):
        raise ParameterError(
            f"samples must be a power of 2 for method 'sobol' (Saltelli's sequence), got {n}"
        )
    seed = v.integer("seed", seed, minimum=0)
    if threads is not None:
        threads = v.integer("threads", threads, minimum=1)
    if not isinstance(per_joint, bool):
        raise ParameterError(f"per_joint must be True or False, got {per_joint!r}")
    cells = cells_for(times)
    space = parameter_space(per_joint)
    problem = _problem(space)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        X = _sample(method, problem, n, seed)
    nominal = np.array([[p.nominal for p in space]])
    common = {"per_joint": per_joint, "times": times, "duration": duration,
              "settle_tol": settle_tol, "threads": threads}  # fmt: skip
    Y0, _ = evaluate(nominal, **common)
    Y, flags = evaluate(X, progress=progress, **common)
    run_of = {
        (ld, c): k
        for k, (ld, c) in enumerate((ld, c) for ld in PAPER_LOADS for c in CONTROLLER_NAMES)
    }
    indices, excluded = {}, {}
    for j, c in enumerate(cells):
        bad = flags[:, run_of[(c.load_kg, c.controller)]] != "ok"
        indices[c.key], excluded[c.key] = _analyse(method, problem, X, Y[:, j], bad, seed)
    result = SensitivityResult(
        method=method,
        samples=n,
        seed=seed,
        settings={
            "duration_s": float(duration),
            "times_s": [float(t) for t in _check_times(times)],
            "per_joint": per_joint,
            "settle_tol": settle_tol,
            "threads": threads,
            "runs": int(6 * (X.shape[0] + 1)),
            "elapsed_s": 0.0,
        },
        parameters=space,
        cells=cells,
        X=X,
        Y=Y,
        flags=flags,
        nominal=Y0[0],
        indices=indices,
        excluded=excluded,
        best=None,
    )
    sc = np.where(result.kept, result.scores(), np.inf)
    best = int(np.argmin(sc)) if np.isfinite(sc).any() else None
    result.settings["elapsed_s"] = time.perf_counter() - t0
    return dataclasses.replace(result, best=best)
