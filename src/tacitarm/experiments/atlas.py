"""The stability atlas of tacit learning: its grids, runs and classes, and the Floquet check.

:func:`tacitarm.reporting.atlas.run_atlas` runs two sweeps into ``out_dir``
(each a resumable store of :mod:`tacitarm.sweeps`, written by
:func:`tacitarm.sweeps.runner.run_sweep`):

``gain/``
    The gain atlas: k from 5 to 80 N/m (:data:`GAIN_K`, 26 values, step
    3 N/m, k = 20 on the grid) by C from 0.02 to 0.6 1/s (:data:`GAIN_C`,
    26 values, log-spaced) at loads 0, 0.5 and 1.0 kg (:data:`GAIN_LOADS`):
    2,028 runs of 70 s on the paper's line.
``direction/``
    The load-by-direction atlas at the paper's gains (k = 20, C = 0.15): load
    0 to 1.5 kg in steps of 0.1 kg (:data:`DIRECTION_LOADS`) by the line's
    tilt from -90 to +90 degrees in steps of 10 (:data:`DIRECTION_TILTS`, a
    half turn): 304 runs of 70 s.

Every run has a *twin* (swept column ``twin`` = 1) started
:data:`TWIN_DQ` = 1e-9 rad away at the shoulder, so that
:func:`~tacitarm.sweeps.classify.classify_run` can tell a chaotic run
(``unsettled``: the two part) from a converged one. The store's ``class``
column is the classification without the twin; the atlas tables
(``gain.parquet``, ``direction.parquet``) hold the class with the twin, the
last cycle's metrics and, on the Floquet sub-grid, the spectral radius.

The Floquet multipliers (:mod:`tacitarm.analysis.floquet`) are computed on
the sub-grid of every :data:`FLOQUET_STRIDE`-th grid value of both axes
(13 x 13 per load of the gain atlas, 8 x 10 of the direction atlas): each
loop runs 70 s from the paper's start, then Newton shooting looks for its
periodic orbit (a second pass starts the loops whose orbit did not close
from a neighbour's closed orbit). The prediction "``converged`` iff the
orbit closed and its spectral radius is below 1" is compared with the
classes in a confusion table.

The heat maps (``*.png``) and the report page ``atlas.html`` are written
atomically.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from tacitarm import _validation as v
from tacitarm.analysis.floquet import LoopSystem, floquet_batch, warmup_states
from tacitarm.paper import PAPER_DURATION, START_POSTURE, paper_gains
from tacitarm.spec import RunSpec
from tacitarm.sweeps.classify import classify_run, run_class_inputs

log = logging.getLogger(__name__)

__all__ = [
    "DIRECTION_LOADS",
    "DIRECTION_TILTS",
    "DURATION_S",
    "FLOQUET_STRIDE",
    "GAIN_C",
    "GAIN_K",
    "GAIN_LOADS",
    "ORBIT_TOL",
    "PAPER_POINT",
    "TWIN_DQ",
    "AtlasExperiment",
    "atlas_run_spec",
    "atlas_table",
    "build_atlas_run",
    "confusion",
    "direction_experiment",
    "floquet_on",
    "gain_experiment",
]

#: Task-space stiffness k of the gain atlas [N/m]: 5 to 80 in steps of 3 (k = 20 included).
GAIN_K = tuple(float(x) for x in np.linspace(5.0, 80.0, 26))
#: Integration gain C of the gain atlas [1/s]: 0.02 to 0.6, 26 log-spaced values.
GAIN_C = tuple(float(x) for x in np.geomspace(0.02, 0.6, 26))
#: Hand loads of the gain atlas [kg] (as the paper states them; the arm carries 0.3 times).
GAIN_LOADS = (0.0, 0.5, 1.0)
#: Hand loads of the direction atlas [kg].
DIRECTION_LOADS = tuple(round(0.1 * i, 10) for i in range(16))
#: Tilts of the line of the direction atlas [degrees], a half turn.
DIRECTION_TILTS = tuple(float(t) for t in range(-90, 91, 10))
#: Length of each run [s] (the paper's).
DURATION_S = PAPER_DURATION
#: Shoulder offset of each run's twin [rad].
TWIN_DQ = 1e-9
#: Floquet sub-grid: every this-many-th value of both axes.
FLOQUET_STRIDE = 2
#: Scaled closure below which an orbit counts as found in the atlas [-].
ORBIT_TOL = 1e-6
#: The paper's operating point (k [N/m], C [1/s]).
PAPER_POINT = (paper_gains().k, paper_gains().C[0])

_QUICK_GAIN = dict(k=(10.0, 20.0, 40.0), C=(0.05, 0.15, 0.4), loads=(0.5,))
_QUICK_DIRECTION = dict(loads=(0.0, 1.0), tilts=(0.0, 60.0))
_QUICK_DURATION_S = 20.0


# --- the experiments -------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class AtlasExperiment:
    """A grid sweep of the tacit-learning run, in the form :func:`run_sweep` takes.

    Parameters
    ----------
    name : str
        The experiment's name.
    grid : mapping of str to sequence
        Swept keys and their values, combined as a Cartesian product (the
        last key varies fastest): ``"gains.k"`` [N/m], ``"gains.C"`` [1/s],
        ``"load_kg"`` [kg], ``"task.tilt_deg"`` [degrees], ``"twin"`` (0 or 1).
    base : mapping
        The values of the keys not swept (same names).
    duration_s : float
        Length of each run [s].
    """

    name: str
    grid: Mapping[str, tuple]
    base: Mapping[str, Any]
    duration_s: float = DURATION_S

    KEYS = ("gains.k", "gains.C", "load_kg", "task.tilt_deg", "twin")

    def __post_init__(self) -> None:
        unknown = sorted(set(self.grid) - set(self.KEYS)) + sorted(set(self.base) - set(self.KEYS))
        if unknown:
            raise v.ParameterError(f"atlas keys must be among {list(self.KEYS)}, got {unknown}")
        for key, values in self.grid.items():
            if len(values) == 0:
                raise v.ParameterError(f"grid[{key!r}] must hold at least one value, got none")
        v.real("duration_s", self.duration_s, positive=True)

    @property
    def run(self) -> dict[str, Any]:
        """The base run (the values not swept)."""
        return {**dict(self.base), "duration_s": self.duration_s}

    @property
    def sweep(self) -> dict[str, list]:
        """The swept keys and their values."""
        return {k: list(vals) for k, vals in self.grid.items()}

    def to_dict(self) -> dict[str, Any]:
        """The experiment as a JSON-ready document (stored in the sweep's manifest)."""
        return {"name": self.name, "kind": "tacitarm-atlas", "run": self.run, "sweep": self.sweep}

    def digest(self) -> str:
        """sha256 of :meth:`to_dict` (canonical JSON)."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    def swept_columns(self) -> list[str]:
        """The swept keys, in grid order."""
        return list(self.grid)

    def specs(self) -> list[dict[str, Any]]:
        """Every run's full parameter set, in sweep order."""
        keys = list(self.grid)
        axes = [list(self.grid[k]) for k in keys]
        out = []
        for combo in np.ndindex(*[len(a) for a in axes]):
            spec = {**dict(self.base)}
            for key, axis, i in zip(keys, axes, combo, strict=True):
                spec[key] = axis[i]
            spec["duration_s"] = self.duration_s
            out.append(spec)
        return out

    def swept_values(self, i: int) -> dict[str, Any]:
        """The swept values of run ``i``."""
        keys = list(self.grid)
        shape = [len(self.grid[k]) for k in keys]
        combo = np.unravel_index(int(i), shape)
        return {k: self.grid[k][int(j)] for k, j in zip(keys, combo, strict=True)}

    def build_run(self, spec: Mapping[str, Any]):
        """The :class:`tacitarm.Run` of ``spec`` (tacit learning on the paper's arm and line)."""
        return build_atlas_run(spec)

    def describe_changes(self, other: AtlasExperiment) -> list[str]:
        """What changed from ``other`` to this experiment, one line per key."""
        a, b = other.to_dict(), self.to_dict()
        lines = []
        for part in ("run", "sweep"):
            for key in sorted(set(a[part]) | set(b[part])):
                if a[part].get(key) != b[part].get(key):
                    lines.append(f"{part}.{key}: {a[part].get(key)!r} -> {b[part].get(key)!r}")
        return lines

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> AtlasExperiment:
        """Rebuild from :meth:`to_dict` output."""
        run = dict(doc["run"])
        duration = run.pop("duration_s")
        return cls(
            doc["name"], {k: tuple(vals) for k, vals in doc["sweep"].items()}, run, duration
        )


def atlas_run_spec(spec: Mapping[str, Any]) -> RunSpec:
    """The :class:`tacitarm.RunSpec` of one atlas spec: tacit learning on the paper's arm,
    gains, line and start, with its ``gains.k`` [N/m], ``gains.C`` [1/s], ``load_kg``
    [kg], ``task.tilt_deg`` [degrees], and for a twin the shoulder offset by
    :data:`TWIN_DQ` [rad]."""
    q0 = list(START_POSTURE)
    if int(spec.get("twin", 0)):
        q0[0] += TWIN_DQ
    return RunSpec(
        controller="tacit",
        gains={"k": float(spec["gains.k"]), "C": float(spec["gains.C"])},
        load_kg=float(spec["load_kg"]),
        task={"kind": "line", "tilt_deg": float(spec.get("task.tilt_deg", 0.0))},
        q0_deg=[math.degrees(x) for x in q0],
        duration_s=float(spec["duration_s"]),
    )


def build_atlas_run(spec: Mapping[str, Any]):
    """The :class:`tacitarm.Run` of one atlas spec (:func:`atlas_run_spec`)."""
    return atlas_run_spec(spec).to_run()


def gain_experiment(quick: bool = False) -> AtlasExperiment:
    """The gain atlas (k by C by load, each with its twin)."""
    k, C, loads = (
        (_QUICK_GAIN["k"], _QUICK_GAIN["C"], _QUICK_GAIN["loads"])
        if quick
        else (GAIN_K, GAIN_C, GAIN_LOADS)
    )
    return AtlasExperiment(
        "gain-atlas-quick" if quick else "gain-atlas",
        {"load_kg": tuple(loads), "gains.C": tuple(C), "gains.k": tuple(k), "twin": (0, 1)},
        {"task.tilt_deg": 0.0},
        _QUICK_DURATION_S if quick else DURATION_S,
    )


def direction_experiment(quick: bool = False) -> AtlasExperiment:
    """The load-by-direction atlas at the paper's gains (each run with its twin)."""
    loads, tilts = (
        (_QUICK_DIRECTION["loads"], _QUICK_DIRECTION["tilts"])
        if quick
        else (DIRECTION_LOADS, DIRECTION_TILTS)
    )
    return AtlasExperiment(
        "direction-atlas-quick" if quick else "direction-atlas",
        {"load_kg": tuple(loads), "task.tilt_deg": tuple(tilts), "twin": (0, 1)},
        {"gains.k": PAPER_POINT[0], "gains.C": PAPER_POINT[1]},
        _QUICK_DURATION_S if quick else DURATION_S,
    )


# --- classification with twins ---------------------------------------------------------------
_PARAMS = ("gains.k", "gains.C", "load_kg", "task.tilt_deg")


def atlas_table(experiment: AtlasExperiment, runs, cycles):
    """One row per primary run: its parameters, class with the twin, last-cycle metrics.

    Parameters
    ----------
    experiment : AtlasExperiment
        The atlas's grid.
    runs, cycles : pandas.DataFrame
        The sweep store's run and cycle tables.
    """
    import pandas as pd

    specs = experiment.specs()
    by_run = dict(iter(cycles.groupby("run", sort=False))) if len(cycles) else {}
    empty = cycles.iloc[0:0]
    index: dict[tuple, int] = {}
    for i, s in enumerate(specs):
        index[(*(s.get(p) for p in _PARAMS), int(s.get("twin", 0)))] = i
    rows = []
    for i, s in enumerate(specs):
        if int(s.get("twin", 0)):
            continue
        key = tuple(s.get(p) for p in _PARAMS)
        j = index.get((*key, 1))
        r = runs.loc[i]
        row = {p: s.get(p) for p in _PARAMS}
        row["run"] = i
        row["twin_run"] = j
        row["status"] = r["status"]
        row["class_no_twin"] = r["class"]
        if r["status"] == "invalid":
            row["class"], row["reason"] = "invalid", r["reason"]
        else:
            status = {
                "status": r["status"],
                "t_stop_s": r["t_stop_s"],
                "reason": r["status_reason"],
            }
            twin = None if j is None else by_run.get(j, empty)
            geo = run_class_inputs(build_atlas_run(s))
            row["class"], row["reason"] = classify_run(
                by_run.get(i, empty), status, twin=twin, **geo
            )
        for c in ("error_rms_m", "energy_j", "share_fb", "share_ff", "n_cycles"):
            row[c] = r[c] if c in r.index else math.nan
        rows.append(row)
    return pd.DataFrame(rows)


# --- Floquet on the sub-grid -----------------------------------------------------------------
def floquet_on(
    table, axes: tuple[str, str], stride: int, warmup: float, threads: int | None
) -> None:
    """Add Floquet columns to ``table`` (in place) on the sub-grid of ``axes``.

    Parameters
    ----------
    table : pandas.DataFrame
        An atlas table (:func:`atlas_table`).
    axes : tuple of str
        The two swept columns of the grid.
    stride : int
        Every ``stride``-th value of each axis is on the sub-grid.
    warmup : float
        Time [s] each loop runs before the shooting.
    threads : int or None
        Threads of the batch.
    """

    for col in ("rho", "rho_check", "closure", "closure_warmup", "h_agreement", "newton"):
        table[col] = math.nan
    table["orbit"] = False
    table["floquet"] = False
    a_vals = sorted(table[axes[0]].unique())
    b_vals = sorted(table[axes[1]].unique())
    a_sub = set(a_vals[::stride])
    b_sub = set(b_vals[::stride])
    sel = table[
        table[axes[0]].isin(a_sub) & table[axes[1]].isin(b_sub) & (table["class"] != "invalid")
    ]
    if sel.empty:
        return
    systems = []
    for _, r in sel.iterrows():
        run = build_atlas_run({**r.to_dict(), "duration_s": warmup, "twin": 0})
        systems.append(LoopSystem(run.arm, run.controller.gains, run.task))
    x0 = warmup_states(systems, START_POSTURE, warmup, threads=threads)
    ok = np.all(np.isfinite(x0), axis=1)
    results: list[Any] = [None] * len(systems)
    idx = np.flatnonzero(ok)
    if idx.size:
        res = floquet_batch([systems[i] for i in idx], x0[idx], threads=threads)
        for i, r in zip(idx, res, strict=True):
            results[i] = r
    # second pass: loops without an orbit start from a neighbour's closed orbit
    pos = {
        (
            a_vals.index(r[axes[0]]),
            b_vals.index(r[axes[1]]),
            r["load_kg"] if "load_kg" not in axes else 0,
        ): n
        for n, (_, r) in enumerate(sel.iterrows())
    }
    retry, seeds = [], []
    for (ia, ib, extra), n in pos.items():
        if results[n] is not None and results[n].closure <= ORBIT_TOL:
            continue
        best = None
        for da, db in ((-stride, 0), (stride, 0), (0, -stride), (0, stride)):
            m = pos.get((ia + da, ib + db, extra))
            if m is not None and results[m] is not None and results[m].closure <= ORBIT_TOL:
                best = m
                break
        if best is not None:
            retry.append(n)
            seeds.append(results[best].state)
    if retry:
        res2 = floquet_batch([systems[n] for n in retry], np.array(seeds), threads=threads)
        for n, r in zip(retry, res2, strict=True):
            if results[n] is None or r.closure < results[n].closure:
                results[n] = dataclasses.replace(
                    r,
                    closure_warmup=(
                        results[n].closure_warmup if results[n] is not None else math.nan
                    ),
                )
    for (label, _), r in zip(sel.iterrows(), results, strict=True):
        table.loc[label, "floquet"] = True
        if r is None:
            continue
        table.loc[label, "rho"] = r.spectral_radius
        table.loc[label, "rho_check"] = r.radius_check
        table.loc[label, "closure"] = r.closure
        table.loc[label, "closure_warmup"] = r.closure_warmup
        table.loc[label, "h_agreement"] = r.h_agreement
        table.loc[label, "newton"] = r.newton_iterations
        table.loc[label, "orbit"] = bool(r.closure <= ORBIT_TOL)


def prediction(table):
    """Floquet's prediction per row: ``"stable orbit"``, ``"unstable orbit"`` or ``"no orbit"``."""
    out = np.where(
        table["orbit"] & (table["rho"] < 1.0),
        "stable orbit",
        np.where(table["orbit"], "unstable orbit", "no orbit"),
    )
    return out


def confusion(table) -> dict[str, dict[str, int]]:
    """Counts of class (rows) by Floquet prediction (columns) over the Floquet sub-grid."""
    sub = table[table["floquet"]]
    pred = prediction(sub)
    classes = ["converged", "slow", "unsettled", "out_of_reach", "diverged", "invalid"]
    cols = ["stable orbit", "unstable orbit", "no orbit"]
    out: dict[str, dict[str, int]] = {}
    for c in classes:
        mask = (sub["class"] == c).to_numpy()
        if mask.any():
            out[c] = {p: int(np.sum(pred[mask] == p)) for p in cols}
    return out
