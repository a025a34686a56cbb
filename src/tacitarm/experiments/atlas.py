"""The stability atlas of tacit learning: where it converges, and what the Floquet theory says.

:func:`run_atlas` runs two sweeps into ``out_dir`` (each a resumable store of
:mod:`tacitarm.sweeps`, written by :func:`tacitarm.sweeps.runner.run_sweep`):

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
import html
import json
import logging
import math
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tacitarm import _validation as v
from tacitarm._io import atomic_path, write_text
from tacitarm.analysis.floquet import LoopSystem, floquet_batch, warmup_states
from tacitarm.paper import (
    START_POSTURE,
)
from tacitarm.plots.atlas import class_map, metric_map, radius_map
from tacitarm.spec import RunSpec
from tacitarm.sweeps import classify as cl
from tacitarm.sweeps.classify import classify_run, run_class_inputs
from tacitarm.sweeps.runner import run_sweep
from tacitarm.sweeps.store import load as load_store

__all__ = [
    "DIRECTION_LOADS",
    "DIRECTION_TILTS",
    "DURATION_S",
    "FLOQUET_STRIDE",
    "GAIN_C",
    "GAIN_K",
    "GAIN_LOADS",
    "TWIN_DQ",
    "AtlasExperiment",
    "AtlasSummary",
    "confusion",
    "direction_experiment",
    "gain_experiment",
    "run_atlas",
]

log = logging.getLogger(__name__)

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
DURATION_S = 70.0
#: Shoulder offset of each run's twin [rad].
TWIN_DQ = 1e-9
#: Floquet sub-grid: every this-many-th value of both axes.
FLOQUET_STRIDE = 2
#: Scaled closure below which an orbit counts as found in the atlas [-].
ORBIT_TOL = 1e-6
#: The paper's operating point (k [N/m], C [1/s]).
PAPER_POINT = (20.0, 0.15)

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


def _atlas_table(experiment: AtlasExperiment, runs, cycles):
    """One row per primary run: its parameters, class with the twin, last-cycle metrics."""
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
def _floquet_on(
    table, axes: tuple[str, str], stride: int, warmup: float, threads: int | None
) -> None:
    """Add Floquet columns to ``table`` (in place) on the sub-grid of ``axes``."""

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


# --- findings --------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class AtlasSummary:
    """What :func:`run_atlas` returns.

    Attributes
    ----------
    out_dir : pathlib.Path
        The atlas folder.
    report : pathlib.Path
        ``atlas.html``.
    tables : dict of str to pathlib.Path
        ``gain`` and ``direction`` atlas tables (Parquet).
    figures : list of pathlib.Path
        The heat maps.
    classes : dict
        Counts by class per atlas (and per load for the gain atlas).
    confusion : dict
        Per atlas, :func:`confusion`.
    findings : list of str
        The report's findings, one sentence each.
    timings : dict of str to float
        Wall time of each stage [s].
    """

    out_dir: Path
    report: Path
    tables: dict[str, Path]
    figures: list[Path]
    classes: dict[str, Any]
    confusion: dict[str, Any]
    findings: list[str]
    timings: dict[str, float]


def _pct(a: int, b: int) -> str:
    return f"{a} of {b} ({100.0 * a / b:.0f} %)" if b else "0 of 0"


def _agreement(table) -> tuple[int, int, list[str]]:
    """Agreement of 'stable orbit' with 'converged' over the sub-grid, and the mismatches."""
    sub = table[table["floquet"]]
    pred = prediction(sub) == "stable orbit"
    conv = (sub["class"] == "converged").to_numpy()
    agree = int(np.sum(pred == conv))
    wrong = []
    for (_, r), p, c in zip(sub.iterrows(), pred, conv, strict=True):
        if p != c:
            wrong.append(r)
    return agree, len(sub), wrong


def _describe_row(r, axes) -> str:
    parts = []
    for a in axes:
        unit = {"gains.k": "N/m", "gains.C": "1/s", "load_kg": "kg", "task.tilt_deg": "deg"}[a]
        name = {"gains.k": "k", "gains.C": "C", "load_kg": "load", "task.tilt_deg": "tilt"}[a]
        parts.append(f"{name} {r[a]:.3g} {unit}")
    rho = "n/a" if not np.isfinite(r["rho"]) else f"{r['rho']:.3g}"
    return f"{', '.join(parts)}: {r['class']}, radius {rho}, orbit {'yes' if r['orbit'] else 'no'}"


def _gain_findings(table) -> list[str]:
    out = []
    for load in sorted(table["load_kg"].unique()):
        t = table[table["load_kg"] == load]
        n = len(t)
        conv = t[t["class"] == "converged"]
        counts = t["class"].value_counts().to_dict()
        line = (
            f"Gain atlas, load {load:g} kg: converged in {_pct(len(conv), n)} of the (k, C) grid"
        )
        if len(conv):
            line += (
                f"; converged runs span k {conv['gains.k'].min():g} to {conv['gains.k'].max():g}"
                f" N/m and C {conv['gains.C'].min():.3g} to {conv['gains.C'].max():.3g} 1/s"
            )
            # the largest converged C at each k: where learning stops working
            edge = conv.groupby("gains.k")["gains.C"].max()
            k20 = t[np.isclose(t["gains.k"], 20.0)]
            if len(k20):
                c_ok = k20[k20["class"] == "converged"]["gains.C"]
                if len(c_ok):
                    line += (
                        f"; at k = 20 N/m it converges for C {c_ok.min():.3g} to "
                        f"{c_ok.max():.3g} 1/s"
                    )
                else:
                    line += "; at k = 20 N/m no C converges"
            line += (
                f"; the largest converged C rises from {edge.iloc[0]:.3g} 1/s at k "
                f"{edge.index[0]:g} to {edge.iloc[-1]:.3g} 1/s at k {edge.index[-1]:g}"
            )
        line += ". Classes: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) + "."
        paper = t[np.isclose(t["gains.k"], PAPER_POINT[0])]
        if len(paper):
            nearest = paper.iloc[(paper["gains.C"] - PAPER_POINT[1]).abs().argsort()[:1]]
            r = nearest.iloc[0]
            line += (
                f" Nearest grid cell to the paper's point (k 20, C {r['gains.C']:.3g}): "
                f"{r['class']}."
            )
        out.append(line)
    return out


def _direction_findings(table) -> list[str]:
    out = []
    for tilt in sorted(table["task.tilt_deg"].unique()):
        t = table[table["task.tilt_deg"] == tilt].sort_values("load_kg")
        ok = t[t["class"] == "converged"]["load_kg"]
        bad = t[t["class"] != "converged"]["load_kg"]
        if bad.empty:
            out.append(
                f"tilt {tilt:+g} deg: converges at every load up to {t['load_kg'].max():g} kg"
            )
        elif ok.empty:
            lo, hi = t["load_kg"].min(), t["load_kg"].max()
            out.append(
                f"tilt {tilt:+g} deg: never converges, at any load from {lo:g} to {hi:g} kg"
            )
        else:
            first_bad = bad.min()
            before = ok[ok < first_bad]
            why = t[t["load_kg"] == first_bad]["class"].iloc[0]
            again = ", ".join(f"{x:g}" for x in sorted(ok[ok > first_bad].tolist()))
            if len(before):
                head = f"converges up to {before.max():g} kg, first fails at {first_bad:g} kg"
            else:
                head = f"fails at {first_bad:g} kg ({why}), the lightest load tried"
                why = ""
            out.append(
                f"tilt {tilt:+g} deg: {head}"
                + (f" ({why})" if why else "")
                + (f"; converges again at {again} kg" if again else "")
            )
    return out


# --- figures and report ----------------------------------------------------------------------
def _pivot(table, x: str, y: str, col: str, xs, ys, fill=np.nan):
    grid = np.full((len(ys), len(xs)), fill, dtype=object if isinstance(fill, str) else float)
    xi = {val: i for i, val in enumerate(xs)}
    yi = {val: i for i, val in enumerate(ys)}
    for _, r in table.iterrows():
        if r[x] in xi and r[y] in yi:
            grid[yi[r[y]], xi[r[x]]] = r[col]
    return grid


def _figure(
    table,
    x: str,
    y: str,
    *,
    title: str,
    log_y: bool,
    xlabel: str,
    ylabel: str,
    mark,
    mark_label: str,
):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    xs = sorted(table[x].unique())
    ys = sorted(table[y].unique())
    conv = table.assign(
        error_mm=np.where(table["class"] == "converged", 1000.0 * table["error_rms_m"], np.nan),
        energy_c=np.where(table["class"] == "converged", table["energy_j"], np.nan),
        fb_c=np.where(table["class"] == "converged", 100.0 * table["share_fb"], np.nan),
    )
    fig, axes = plt.subplots(2, 3, figsize=(17, 9.5), constrained_layout=True)
    kw = dict(xlabel=xlabel, ylabel=ylabel, log_y=log_y, mark=mark, mark_label=mark_label)
    metric_map(
        xs,
        ys,
        _pivot(conv, x, y, "error_mm", xs, ys),
        ax=axes[0, 0],
        title="converged RMS error (last cycle)",
        cbar_label="mm",
        log_values=True,
        **kw,
    )
    metric_map(
        xs,
        ys,
        _pivot(conv, x, y, "energy_c", xs, ys),
        ax=axes[0, 1],
        title="converged energy (last cycle)",
        cbar_label="J",
        log_values=True,
        **kw,
    )
    metric_map(
        xs,
        ys,
        _pivot(conv, x, y, "fb_c", xs, ys),
        ax=axes[0, 2],
        title="converged FB share (last cycle)",
        cbar_label="%",
        cmap="magma",
        **kw,
    )
    classes = _pivot(table, x, y, "class", xs, ys, fill="invalid")
    class_map(xs, ys, classes, ax=axes[1, 0], title="class (with twin)", **kw)
    fl = table[table["floquet"]]
    if len(fl):
        fx = sorted(fl[x].unique())
        fy = sorted(fl[y].unique())
        rho = _pivot(fl, x, y, "rho", fx, fy)
        orbit = _pivot(fl.assign(orb=fl["orbit"].astype(float)), x, y, "orb", fx, fy) == 1.0
        radius_map(
            fx,
            fy,
            rho,
            closed=orbit,
            ax=axes[1, 1],
            title="Floquet spectral radius (hatched: no orbit found)",
            **kw,
        )
        pred = fl.assign(pred=prediction(fl))
        pc = _pivot(pred, x, y, "pred", fx, fy, fill="no orbit")
        code = {"stable orbit": "converged", "unstable orbit": "unsettled", "no orbit": "diverged"}
        class_map(
            fx,
            fy,
            np.vectorize(code.get)(pc),
            ax=axes[1, 2],
            legend=False,
            title="Floquet prediction: green stable orbit,\norange unstable, red none",
            **kw,
        )
    else:
        axes[1, 1].set_axis_off()
        axes[1, 2].set_axis_off()
    fig.suptitle(title)
    return fig


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90)
    plt.close(fig)
    return path


def _table_html(conf: Mapping[str, Mapping[str, int]]) -> str:
    cols = ["stable orbit", "unstable orbit", "no orbit"]
    head = "<tr><th>class \\ Floquet</th>" + "".join(f"<th>{c}</th>" for c in cols) + "</tr>"
    body = "".join(
        f"<tr><td>{html.escape(k)}</td>" + "".join(f"<td>{row[c]}</td>" for c in cols) + "</tr>"
        for k, row in conf.items()
    )
    return f"<table border=1 cellpadding=4>{head}{body}</table>"


def _write_parquet(df, path: Path) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(df.reset_index(drop=True), preserve_index=False)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)
    return path


def _img(path: Path) -> str:
    return f'<p><img src="{html.escape(path.name)}" style="max-width:100%"></p>'


def _report(out: Path, sections: list[tuple[str, str]]) -> Path:
    css = "body{font-family:sans-serif;max-width:1200px;margin:auto} td,th{text-align:right}"
    body = "".join(f"<h2>{html.escape(h)}</h2>{t}" for h, t in sections)
    doc = (
        "<!doctype html><html><head><meta charset='utf-8'><title>tacitarm stability atlas"
        f"</title><style>{css}</style></head><body><h1>The stability atlas of tacit learning"
        f"</h1>{body}</body></html>"
    )
    return write_text(out / "atlas.html", doc)


def _ul(items: Sequence[str]) -> str:
    return "<ul>" + "".join(f"<li>{html.escape(s)}</li>" for s in items) + "</ul>"


def _ordinal(n: int) -> str:
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


def _radii(rho) -> str:
    lo, hi = float(rho.min()), float(rho.max())
    return f"radius {lo:.3g}" if f"{lo:.3g}" == f"{hi:.3g}" else f"radii {lo:.3g} to {hi:.3g}"


def _runs(n: int, one: str, many: str) -> str:
    return f"{n} {one if n == 1 else many}"


def _floquet_text(name: str, table, axes) -> tuple[list[str], str]:
    agree, total, wrong = _agreement(table)
    sub = table[table["floquet"]]
    lines = []
    if total:
        lines.append(
            f"{name}: the prediction 'converged iff the periodic orbit closed and its spectral "
            f"radius is below 1' agrees with the class in {_pct(agree, total)} of the "
            f"{total} Floquet cells"
        )
        orb = sub[sub["orbit"]]
        if len(orb):
            lines.append(
                f"{name}: the orbit closed in {_pct(len(orb), total)} cells; median "
                f"finite-difference agreement between h = 1e-6 and 1e-5: "
                f"{np.nanmedian(orb['h_agreement']):.2g} (monodromy, relative)"
            )
        conv = sub[(sub["class"] == "converged") & sub["orbit"]]
        if len(conv):
            lines.append(
                f"{name}: converged runs have {_radii(conv['rho'])} (median "
                f"{conv['rho'].median():.3g})"
            )
        slow = sub[(sub["class"] == "slow") & sub["orbit"]]
        n_cyc = int(np.nanmax(sub["n_cycles"])) if len(sub) else 0
        stable, unstable = slow[slow["rho"] < 1.0], slow[slow["rho"] >= 1.0]
        unknown = len(slow) - len(stable) - len(unstable)  # a closed orbit without a radius
        if len(stable):
            lines.append(
                f"{name}: {_runs(len(stable), 'slow run has', 'slow runs have')} a stable "
                f"orbit ({_radii(stable['rho'])}): "
                f"stable but slow, the run is too short (radius^{n_cyc} = "
                f"{stable['rho'].max() ** n_cyc:.2g} at the largest, over the run's {n_cyc} "
                "cycles)"
            )
        if len(unstable):
            lines.append(
                f"{name}: {_runs(len(unstable), 'slow run has', 'slow runs have')} a closed "
                f"but unstable orbit ({_radii(unstable['rho'])}): their error still falls, so "
                "they are not necessarily heading for that orbit; where they go is not checked"
            )
        if unknown:
            lines.append(
                f"{name}: {_runs(unknown, 'slow run has', 'slow runs have')} a closed orbit "
                "whose radius could not be computed"
            )
    mism = "".join(f"<li>{html.escape(_describe_row(r, axes))}</li>" for r in wrong[:40])
    more = f"<p>... and {len(wrong) - 40} more</p>" if len(wrong) > 40 else ""
    text = (
        _ul(lines)
        + _table_html(confusion(table))
        + (
            f"<p>Cells where the prediction and the class differ ({len(wrong)}):</p>"
            f"<ul>{mism}</ul>{more}"
            if wrong
            else "<p>No cell where they differ.</p>"
        )
    )
    return lines, text


def run_atlas(
    out_dir: str | Path,
    *,
    quick: bool = False,
    threads: int | None = None,
    progress: Any = None,
    floquet: bool = True,
) -> AtlasSummary:
    """Run the gain and the load-by-direction atlases, classify, analyse, draw and report.

    Parameters
    ----------
    out_dir : str or path-like
        The atlas folder (created; rerunning resumes the two sweeps, which
        are stored in ``gain/`` and ``direction/``).
    quick : bool
        A small grid of 20 s runs (3 x 3 gains at 0.5 kg, 2 loads x 2 tilts), for tests.
    threads : int, optional
        numba threads (default: all cores).
    progress : None, bool, str or callable
        As for :func:`tacitarm.sweeps.runner.run_sweep`.
    floquet : bool
        Compute the Floquet multipliers on the sub-grid (default).

    Returns
    -------
    AtlasSummary
    """

    if quick not in (True, False):
        raise v.ParameterError(f"quick must be True or False, got {quick!r}")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise v.ParameterError(f"out_dir {str(out)!r} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    timings: dict[str, float] = {}
    stride = 1 if quick else FLOQUET_STRIDE
    specs = {
        "gain": (gain_experiment(quick), ("gains.k", "gains.C")),
        "direction": (direction_experiment(quick), ("task.tilt_deg", "load_kg")),
    }
    tables = {}
    paths: dict[str, Path] = {}
    for name, (exp, axes) in specs.items():
        t0 = time.perf_counter()
        run_sweep(exp, out / name, threads=threads, progress=progress)
        timings[f"{name} sweep"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        runs, cycles = load_store(out / name)
        table = _atlas_table(exp, runs, cycles)
        timings[f"{name} classify"] = time.perf_counter() - t0
        if floquet:
            t0 = time.perf_counter()
            _floquet_on(table, axes, stride, exp.duration_s, threads)
            timings[f"{name} Floquet"] = time.perf_counter() - t0
        else:
            for col in ("rho", "rho_check", "closure", "closure_warmup", "h_agreement", "newton"):
                table[col] = math.nan
            table["orbit"] = False
            table["floquet"] = False
        tables[name] = table
        paths[name] = _write_parquet(table, out / f"{name}.parquet")
    t0 = time.perf_counter()
    figures = []
    g = tables["gain"]
    for load_kg in sorted(g["load_kg"].unique()):
        fig = _figure(
            g[g["load_kg"] == load_kg],
            "gains.k",
            "gains.C",
            title=f"Gain atlas, load {load_kg:g} kg ({len(g[g['load_kg'] == load_kg])} runs "
            "of the paper's line)",
            log_y=True,
            xlabel="k [N/m]",
            ylabel="C [1/s]",
            mark=PAPER_POINT,
            mark_label="paper (k 20, C 0.15)",
        )
        figures.append(_save(fig, out / f"gain_load{load_kg:g}kg.png"))
    d = tables["direction"]
    fig = _figure(
        d,
        "task.tilt_deg",
        "load_kg",
        title="Load by direction at the paper's gains (k 20, C 0.15)",
        log_y=False,
        xlabel="tilt of the line [deg]",
        ylabel="load [kg]",
        mark=(0.0, 0.5),
        mark_label="paper (vertical, 0.5 kg)",
    )
    figures.append(_save(fig, out / "direction.png"))
    timings["figures"] = time.perf_counter() - t0
    classes = {
        "gain": {
            f"{ld:g} kg": g[g["load_kg"] == ld]["class"].value_counts().to_dict()
            for ld in sorted(g["load_kg"].unique())
        },
        "direction": d["class"].value_counts().to_dict(),
    }
    conf = {"gain": confusion(g), "direction": confusion(d)}
    findings = _gain_findings(g)
    dir_lines = _direction_findings(d)
    fl_g, fl_g_html = _floquet_text("gain atlas", g, ("gains.k", "gains.C", "load_kg"))
    fl_d, fl_d_html = _floquet_text("direction atlas", d, ("task.tilt_deg", "load_kg"))
    findings += dir_lines + fl_g + fl_d

    d_s = specs["gain"][0].duration_s
    every = "every" if stride == 1 else f"every {_ordinal(stride)}"
    rules = (
        f"<p>Classes (tacitarm.sweeps.classify, in this order): <b>diverged</b> (the engine "
        f"stopped the run); <b>out_of_reach</b> (target beyond the arm's reach, or the last "
        f"cycle's RMS error above the line's length); <b>unsettled</b> if the twin started "
        f"{TWIN_DQ:g} rad away differs by more than {cl.PART_TOL:g} (relative) in the last "
        f"{cl.WINDOW} cycles (chaotic); <b>converged</b> (error and energy change by less than "
        f"{100 * cl.CONVERGED_TOL:g} % per cycle over the last {cl.WINDOW} cycles); <b>slow</b> "
        "(not converged, error falling in each of those cycles); <b>unsettled</b> otherwise.</p>"
        f"<p>Floquet: the return map over one period (2 s) of (q, qd, learned integral), by "
        f"central differences (h = 1e-6, checked against 1e-5) about the periodic orbit found "
        f"by a {d_s:g} s run and Newton shooting (an orbit counts as found when the scaled "
        f"closure is below {ORBIT_TOL:g}); on {every} grid value of both axes.</p>"
    )
    if quick:
        rules = (
            f"<p><b>Quick atlas</b> (<code>--quick</code>): a coarse grid of {len(g)} gain and "
            f"{len(d)} direction cells, runs of {d_s:g} s instead of {DURATION_S:g} s, so runs "
            f"that converge in {DURATION_S:g} s may read slow or unsettled here; for the "
            "findings, run the full atlas.</p>" + rules
        )
    sections = [
        ("How to read this", rules),
        (
            "Where tacit learning stops working: gains",
            _ul(findings[: len(_gain_findings(g))]) + "".join(_img(p) for p in figures[:-1]),
        ),
        (
            "Where tacit learning stops working: load and direction",
            _ul(dir_lines) + _img(figures[-1]),
        ),
        ("Does the spectral radius crossing 1 predict the boundary? Gain atlas", fl_g_html),
        ("Does the spectral radius crossing 1 predict the boundary? Direction atlas", fl_d_html),
        ("Timings", _ul([f"{k}: {val:.1f} s" for k, val in timings.items()])),
    ]
    report = _report(out, sections)
    log.info("atlas written to %s", report)
    return AtlasSummary(out, report, paths, figures, classes, conf, findings, timings)
