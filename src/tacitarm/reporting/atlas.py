"""The stability atlas's pipeline: run its sweeps, classify, analyse, draw and write the report.

:func:`run_atlas` runs the two atlases of :mod:`tacitarm.experiments.atlas`
(the gain atlas and the load-by-direction atlas, each a resumable sweep store),
adds the twin classification and the Floquet check, draws the heat maps
(``*.png``) and writes the report page ``atlas.html``, every file atomically.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from pathlib import Path
from typing import Any

from tacitarm import _validation as v
from tacitarm.experiments.atlas import (
    DURATION_S,
    FLOQUET_STRIDE,
    ORBIT_TOL,
    PAPER_POINT,
    TWIN_DQ,
    atlas_table,
    confusion,
    direction_experiment,
    floquet_on,
    gain_experiment,
)
from tacitarm.reporting._atlas_html import (
    _direction_findings,
    _figure,
    _floquet_text,
    _gain_findings,
    _img,
    _ordinal,
    _report,
    _save,
    _ul,
    _write_parquet,
)
from tacitarm.sweeps import classify as cl
from tacitarm.sweeps.runner import run_sweep
from tacitarm.sweeps.store import load as load_store

__all__ = ["AtlasSummary", "run_atlas"]

log = logging.getLogger(__name__)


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
        Per atlas, :func:`tacitarm.experiments.atlas.confusion`.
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
        table = atlas_table(exp, runs, cycles)
        timings[f"{name} classify"] = time.perf_counter() - t0
        if floquet:
            t0 = time.perf_counter()
            floquet_on(table, axes, stride, exp.duration_s, threads)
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
