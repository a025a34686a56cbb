"""Figures of the force-field experiment (:mod:`tacitarm.experiments.forcefield`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tacitarm import _validation as v
from tacitarm.metrics.cycles import segment_rows
from tacitarm.plots._files import figure_folder, figure_formats, save_figure
from tacitarm.plots._layout import grid

__all__ = [
    "forcefield_figure",
    "make_forcefield_figures",
    "plot_hand_paths",
    "plot_learning_curves",
]

_PHASE_COLOURS = {
    "baseline": "0.5",
    "field": "tab:red",
    "catch": "tab:blue",
    "washout": "tab:green",
}


def _ax(ax):
    from matplotlib.axes import Axes

    if ax is None:
        from matplotlib.figure import Figure

        return Figure().subplots()
    if not isinstance(ax, Axes):
        raise v.ParameterError(f"ax must be a matplotlib Axes or None, got {type(ax).__name__}")
    return ax


def plot_learning_curves(result, controller: str, *, ax=None) -> dict[str, Any]:
    """The change of each trial's path deviation from baseline [mm], coloured by phase.

    Returns ``{"points": {phase: PathCollection}, "zero": Line2D}``.
    """
    ax = _ax(ax)
    if controller not in result.curves:
        raise v.ParameterError(
            f"controller must be one of {sorted(result.curves)}, got {controller!r}"
        )
    dev = 1000.0 * np.asarray(result.curves[controller]["field_effect_m"])
    k = np.arange(1, dev.size + 1)
    drawn = {}
    for phase, colour in _PHASE_COLOURS.items():
        sel = result.phases == phase
        if np.any(sel):
            drawn[phase] = ax.scatter(k[sel], dev[sel], s=12, color=colour, label=phase)
    zero = ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("trial")
    ax.set_ylabel("path deviation change from baseline [mm]")
    ax.set_title(f"{controller}: status {result.curves[controller]['status']}")
    ax.legend(loc="best", fontsize="small")
    return {"points": drawn, "zero": zero}


def plot_hand_paths(result, controller: str, trials, *, ax=None, label: str = "") -> list:
    """Hand paths [m] of the reach out of the given trials (indices from 0)."""

    ax = _ax(ax)
    res = result.runs[controller]
    bounds = segment_rows(res)
    task = res.task
    dt = res.sample_dt
    lo, hi = round(task.hold / dt), round((task.hold + task.reach + task.dwell) / dt)
    lines = []
    for k in trials:
        if not 0 <= k < bounds.shape[0]:
            raise v.ParameterError(f"trials must be in [0, {bounds.shape[0] - 1}], got {k!r}")
        a = bounds[k, 0]
        p = res.endpoint[a + lo : a + hi]
        (line,) = ax.plot(p[:, 0], p[:, 1], lw=1.0)
        lines.append(line)
    targets = task.targets()
    ax.scatter(targets[:, 0], targets[:, 1], marker="o", s=20, facecolors="none", edgecolors="k")
    ax.plot(*task.centre, "k+")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(label or controller)
    return lines


def make_forcefield_figures(result, out_dir, formats=("png",)) -> dict[str, list[Path]]:
    """Learning curves and hand paths (baseline, early and late field, after-effect).

    Parameters
    ----------
    result : ForceFieldResult
        From :func:`tacitarm.experiments.forcefield.forcefield`.
    out_dir : str or path-like
        Created when missing.
    formats : str or sequence of str
        Any of :data:`tacitarm.plots.bastian.FIGURE_FORMATS`.

    Returns
    -------
    dict
        ``controller -> [Path, ...]`` (``forcefield_<controller>.<format>``).
    """
    formats = figure_formats(formats)
    out = figure_folder(out_dir)
    paths: dict[str, list] = {}
    for name in result.curves:
        paths[name] = save_figure(
            forcefield_figure(result, name), out, f"forcefield_{name}", formats
        )
    return paths


def forcefield_figure(result: Any, controller: str) -> Any:
    """One controller's learning curves (top) and hand paths at four moments (bottom).

    Parameters
    ----------
    result : ForceFieldResult
        From :func:`tacitarm.experiments.forcefield.forcefield`.
    controller : str
        A controller of ``result.curves``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    ph = result.phases
    field = np.flatnonzero(ph == "field")
    wash = np.flatnonzero(ph == "washout")
    base = np.flatnonzero(ph == "baseline")
    fig = Figure(figsize=(12, 7))
    axes = fig.subplot_mosaic(
        [["curve", "curve", "curve", "curve"], ["base", "early", "late", "after"]],
        gridspec_kw=grid(fig, 2, 4),
    )
    plot_learning_curves(result, controller, ax=axes["curve"])
    picks = {
        "base": (base[-8:], "baseline"),
        "early": (field[:8], "early in the field"),
        "late": (field[-8:], "late in the field"),
        "after": (wash[:8], "after-effect"),
    }
    for key, (trials, label) in picks.items():
        plot_hand_paths(result, controller, trials, ax=axes[key], label=f"{controller}: {label}")
    return fig
