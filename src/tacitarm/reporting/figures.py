"""The paper's figures (results section), drawn from its runs into an output folder.

:data:`FIGURES` maps each figure's name (``fig3`` ... ``fig9``) to the function
that draws it from :func:`tacitarm.experiments.paper_runs.run_paper`'s runs;
:func:`make_figures` writes them all through the one figure writer
(:mod:`tacitarm.plots._files`: formats and folder checked, each file atomic).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from tacitarm import _validation as v
from tacitarm.experiments.paper_runs import PaperRuns
from tacitarm.paper import PAPER_LOADS, PAPER_MASS_SCALE
from tacitarm.plots import (
    energy_unit,
    plot_cycle_metrics,
    plot_endpoint_trajectory,
    plot_feedback_integral,
    plot_feedback_integral_cycles,
    plot_joint_pair,
    plot_phase_portrait,
)
from tacitarm.plots._files import FIGURE_FORMATS, figure_folder, figure_formats, save_figure
from tacitarm.plots._layout import grid, panels

__all__ = ["FIGURES", "FIGURE_FORMATS", "make_figures"]

Progress = Callable[[str], None] | None

_CTRL_TITLE = {
    "pd": "(A) PD feedback",
    "tacit": "(B) tacit learning",
    "high_gain_pd": "high-gain PD",
}


def _load(load: float) -> str:
    return f"{load:g} kg load"


def fig3(runs: PaperRuns):
    """Endpoint trajectories, PD (cool) and tacit (jet), both loads."""

    fig, axes = panels(2, 2, (9, 8.5))
    for i, load in enumerate(PAPER_LOADS):
        for j, ctrl in enumerate(("pd", "tacit")):
            ax = axes[i, j]
            plot_endpoint_trajectory(runs.results[(ctrl, load)], ax=ax)
            ax.set_title(f"{_CTRL_TITLE[ctrl]}, {_load(load)}")
            ax.legend(loc="upper left", fontsize=8)
    return fig


def fig4(runs: PaperRuns, load: float = 0.5):
    """Phase portraits of the three joints, PD against tacit, neutral posture marked."""

    fig, axes = panels(2, 3, (13, 7.5), (0.95, 0.8, 0.55, 0.35, 1.25, 0.75))
    for i, ctrl in enumerate(("pd", "tacit")):
        res = runs.results[(ctrl, load)]
        for j in range(res.n_joints if res.n_joints <= 3 else 3):
            lc = plot_phase_portrait(res, j, ax=axes[i, j])
            axes[i, j].set_title(f"{_CTRL_TITLE[ctrl]}, {_load(load)}: {res.arm.joint_names[j]}")
        fig.colorbar(
            lc, ax=axes[i, :].tolist(), label="time [s]", aspect=30, fraction=0.03, pad=0.02
        )
    return fig


def fig5(runs: PaperRuns):
    """Shoulder against elbow angle, both loads, PD and tacit, with the correlation."""

    fig, axes = panels(2, 2, (10, 8.5), (0.9, 0.75, 0.55, 0.6, 1.35, 1.0))
    for j, ctrl in enumerate(("pd", "tacit")):
        for i, load in enumerate(PAPER_LOADS):
            r = runs.metrics[(ctrl, load)].correlation[-1]
            lc = plot_joint_pair(runs.results[(ctrl, load)], ax=axes[i, j])
            axes[i, j].set_title(f"{_CTRL_TITLE[ctrl]}, {_load(load)}\n"
                                 f"r = {r:.2f} (shoulder-elbow correlation, last cycle)",
                                 fontsize=10)  # fmt: skip
            axes[i, j].legend(loc="lower left", fontsize=8)
        fig.colorbar(
            lc, ax=axes[:, j].tolist(), label="time [s]", aspect=40, fraction=0.06, pad=0.05
        )
    return fig


def fig6(runs: PaperRuns, load: float = 0.5):
    """The wrist's integrated torque term: computed for PD, applied by tacit.

    Top: over the whole run; middle: every cycle overlaid against the time
    within the cycle; bottom: the same less each cycle's mean, the shape
    the term converges to.
    """

    fig, axes = panels(3, 2, (11, 10.5), (1.05, 0.75, 0.55, 0.35, 1.5, 0.75))
    for j, ctrl in enumerate(("pd", "tacit")):
        res = runs.results[(ctrl, load)]
        wrist = res.n_joints - 1  # PD does not apply the term; its gains still hold C
        plot_feedback_integral(res, wrist, ax=axes[0, j])
        lc = plot_feedback_integral_cycles(res, wrist, ax=axes[1, j])
        plot_feedback_integral_cycles(res, wrist, ax=axes[2, j], centred=True)
        what = "computed, not applied" if ctrl == "pd" else "applied as feedforward"
        axes[0, j].set_title(f"{_CTRL_TITLE[ctrl]}, {_load(load)} ({what})")
        axes[1, j].set_title("every cycle overlaid, coloured by time", fontsize=10)
        axes[2, j].set_title("within-cycle shape: each cycle less its mean", fontsize=10)
        fig.colorbar(
            lc, ax=axes[:, j].tolist(), label="time [s]", aspect=40, fraction=0.06, pad=0.05
        )
    return fig


def _cycle_limits(runs: PaperRuns, load: float) -> list[tuple[float, float]]:
    """Common y-limits of the error, energy and energy-per-joint panels of Figs. 7 and 8."""
    ms = [runs.metrics[(c, load)] for c in ("tacit", "pd") if (c, load) in runs.metrics]
    tops = [
        max(float(np.nanmax(m.error_rms)) for m in ms),
        max(float(np.nanmax([m.energy, m.energy_ff, m.energy_fb])) for m in ms),
        max(float(np.nanmax(m.energy_joint)) for m in ms),
    ]
    # a little room below zero, so that a zero line (FF of PD) is not hidden by the axis
    return [(-0.03 * t, 1.05 * t) if t > 0 else (-0.03, 1.0) for t in tops]


def _cycles_fig(runs: PaperRuns, ctrl: str, load: float):

    fig, axes = panels(3, 1, (7, 8), (0.95, 1.3, 0.55, 0.35, 0.9, 0.45))
    col = axes[:, 0]
    res, m = runs.results[(ctrl, load)], runs.metrics[(ctrl, load)]
    plot_cycle_metrics(m, col, joint_names=res.arm.joint_names)
    unit = energy_unit(m.energy_reading)
    col[0].text(0.98, 0.93, f"last cycle: {m.error_rms[-1]:.3f} m", transform=col[0].transAxes,
                ha="right", va="top")  # fmt: skip
    col[1].text(0.98, 0.93, f"last cycle: total {m.energy[-1]:.1f} {unit}\n"
                f"FF {m.energy_ff[-1]:.1f} {unit}, FB {m.energy_fb[-1]:.1f} {unit}",
                transform=col[1].transAxes, ha="right", va="top")  # fmt: skip
    for ax, lim in zip(col, _cycle_limits(runs, load), strict=True):
        ax.set_ylim(*lim)
        ax.set_xlim(0.0, None)
    col[0].set_title(f"{_CTRL_TITLE[ctrl]}, {_load(load)} (same scales in Figs. 7 and 8)")
    return fig


def fig7(runs: PaperRuns):
    """Tacit with 0.5 kg per cycle: error, energy (total/FF/FB), energy per joint."""
    return _cycles_fig(runs, "tacit", 0.5)


def fig8(runs: PaperRuns):
    """The same for PD with 0.5 kg, on Fig. 7's scales."""
    return _cycles_fig(runs, "pd", 0.5)


def fig9(runs: PaperRuns):
    """Multidirectional reaching: one panel per direction, then error and energy per cycle."""
    from matplotlib.figure import Figure

    n = len(runs.directions)
    fig = Figure(figsize=(5.0 * max(n, 2), 9.0))
    top = [f"d{d}" for d in range(n) for _ in range(2)]
    half = n  # the bottom row: error on the left half, energy on the right half
    bottom = ["err"] * half + ["energy"] * half
    spec = grid(fig, 2, 2 * n, (0.8, 0.25, 0.55, 0.55, 0.9, 0.95))
    axd = fig.subplot_mosaic([top, bottom], height_ratios=[1.5, 1.0], gridspec_kw=spec)
    for d, (res, _) in enumerate(runs.directions):
        ax = axd[f"d{d}"]
        plot_endpoint_trajectory(res, ax=ax, shoulder=True)
        tilt = math.degrees(res.task.tilt)
        ax.lines[0].set_label(f"target line (Fig. 3's line rotated {tilt:.0f}°)")
        load = res.arm.load_mass / PAPER_MASS_SCALE
        ax.set_title(f"direction {d + 1}: line rotated {tilt:.0f}°\n"
                     f"tacit learning, {_load(load)}", fontsize=10)  # fmt: skip
        ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    colours = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple")
    unit = "J"
    for d, (res, m) in enumerate(runs.directions):
        c = colours[d % len(colours)]
        label = f"direction {d + 1} ({math.degrees(res.task.tilt):.0f}°)"
        axd["err"].plot(m.t_end, m.error_rms, ".-", color=c, label=label)
        axd["energy"].plot(m.t_end, m.energy, ".-", color=c, label=label)
        unit = energy_unit(m.energy_reading)
        if m.energy_reading != "abs_work":
            unit += f"] ({m.energy_reading}"
    axd["err"].set_ylabel("RMS error per cycle [m]")
    axd["energy"].set_ylabel(f"energy per cycle [{unit}]")
    axd["energy"].set_yscale("log")
    for key in ("err", "energy"):
        axd[key].set_xlabel("time [s] (end of cycle)")
        axd[key].grid(True, alpha=0.3, which="both")
        axd[key].set_xlim(0.0, None)
        axd[key].legend(fontsize=8, loc="best")
    axd["err"].set_ylim(0.0, None)
    return fig


FIGURES = {"fig3": fig3, "fig4": fig4, "fig5": fig5, "fig6": fig6, "fig7": fig7, "fig8": fig8,
           "fig9": fig9}  # fmt: skip


def make_figures(
    runs: PaperRuns,
    out_dir: str | Path,
    *,
    formats: str | Sequence[str] = ("png", "svg"),
    dpi: float = 110.0,
    progress: Progress = None,
    only: Sequence[str] | None = None,
) -> dict[str, list[Path]]:
    """Draw every figure (or those in ``only``) into ``out_dir``; return ``name -> [paths]``.

    Every file is written under a temporary name beside its final one and
    renamed when complete, so an interrupted call leaves no partial figure.

    Parameters
    ----------
    runs : PaperRuns
        From :func:`tacitarm.experiments.paper_runs.run_paper`.
    out_dir : str or path-like
        Created when missing.
    formats : str or sequence of str
        Any of :data:`FIGURE_FORMATS`.
    dpi : float
        Resolution of raster formats [dots per inch].
    progress : callable, optional
        Called with one line before each figure.
    only : sequence of str, optional
        Names of :data:`FIGURES` to draw (in :data:`FIGURES`' order); default all.

    Returns
    -------
    dict
        ``"fig3" -> [Path, ...]`` in the order of ``formats``.
    """
    formats = figure_formats(formats)
    dpi = v.real("dpi", dpi, positive=True)
    if progress is not None and not callable(progress):
        raise v.ParameterError(f"progress must be a callable or None, got {v._fmt(progress)}")
    if only is not None and (isinstance(only, str) or not all(n in FIGURES for n in only)):
        raise v.ParameterError(
            f"only must be a sequence of figure names of {tuple(FIGURES)}, got {v._fmt(only)}"
        )
    out = figure_folder(out_dir)
    paths: dict[str, list[Path]] = {}
    for name, build in FIGURES.items():
        if only is not None and name not in only:
            continue
        if progress:
            progress(f"drawing {name}")
        paths[name] = save_figure(build(runs), out, name, formats, dpi)
    return paths
