"""Figures of the contrast run (:mod:`tacitarm.experiments.contrasts`).

Each ``plot_*`` function takes ``ax=`` and returns the lines it drew, one per
controller; :func:`make_contrast_figures` draws them all for every load and
writes the figure atomically. Nothing here simulates.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

from tacitarm import _validation as v
from tacitarm.plots._files import FIGURE_FORMATS, figure_folder, figure_formats, save_figure
from tacitarm.plots._layout import grid

__all__ = [
    "CONTRAST_FORMATS",
    "contrast_figure",
    "make_contrast_figures",
    "plot_contrast_energy",
    "plot_contrast_error",
    "plot_contrast_fb_share",
]

CONTRAST_FORMATS = FIGURE_FORMATS
#: One colour per controller.
COLOURS = {"pd": "tab:gray", "tacit": "tab:red", "fel_ik": "tab:blue", "fel_optimal": "tab:green"}


def _ax(ax: Any) -> Axes:
    from matplotlib.axes import Axes

    if ax is None:
        import matplotlib.pyplot as plt

        return plt.gca()
    if not isinstance(ax, Axes):
        raise v.ParameterError(f"ax must be a matplotlib Axes or None, got {type(ax).__name__}")
    return ax


def _contrasts(result: Any) -> Any:
    """``result`` if it reads like :class:`tacitarm.experiments.contrasts.Contrasts`.

    The plots take data: any object with ``controllers``, ``loads``, ``metrics``
    and ``labels`` (what the contrast run returns) is drawn.
    """
    if not all(hasattr(result, a) for a in ("controllers", "loads", "metrics", "labels")):
        raise v.ParameterError(
            "result must be what tacitarm.experiments.contrasts.contrasts returns (with "
            f"controllers, loads, metrics and labels), got {type(result).__name__}"
        )
    return result


def _check(result: Any, load_kg: float) -> float:
    _contrasts(result)
    load = v.real("load_kg [kg]", load_kg, nonnegative=True)
    if load not in result.loads:
        raise v.ParameterError(f"load_kg [kg] must be one of {list(result.loads)}, got {load!r}")
    return load


def _per_cycle(result: Any, load_kg: float, attr: str, scale: float, ax: Any, ylabel: str):
    load = _check(result, load_kg)
    ax = _ax(ax)
    lines: list[Line2D] = []
    for c in result.controllers:
        m = result.metrics.get((c, load))
        if m is None:
            continue
        (line,) = ax.plot(
            m.t_end,
            scale * getattr(m, attr),
            marker=".",
            ms=3,
            lw=1.2,
            color=COLOURS[c],
            label=result.labels.get(c, c),
        )
        lines.append(line)
    ax.set_xlabel("end of cycle [s]")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    return lines


def plot_contrast_error(result: Any, load_kg: float, *, ax: Any = None) -> list[Line2D]:
    """Per-cycle RMS endpoint error [m] of each controller at ``load_kg`` [kg] (log scale)."""
    ax = _ax(ax)
    lines = _per_cycle(result, load_kg, "error_rms", 1.0, ax, "RMS error [m]")
    ax.set_yscale("log")
    return lines


def plot_contrast_energy(result: Any, load_kg: float, *, ax: Any = None) -> list[Line2D]:
    """Per-cycle energy [J] of each controller at ``load_kg`` [kg]."""
    unit = "N² m² s" if result.settings.get("energy") == "torque_squared" else "J"
    return _per_cycle(result, load_kg, "energy", 1.0, ax, f"energy per cycle [{unit}]")


def plot_contrast_fb_share(result: Any, load_kg: float, *, ax: Any = None) -> list[Line2D]:
    """Per-cycle feedback share of the energy [%] of each controller at ``load_kg`` [kg]."""
    return _per_cycle(result, load_kg, "share_fb", 100.0, ax, "FB share of energy [%]")


def contrast_figure(result: Any) -> Figure:
    """Error, energy and FB share (rows) per load (columns) for every controller."""
    from matplotlib.figure import Figure

    _contrasts(result)
    loads = result.loads
    fig = Figure(figsize=(5.0 * len(loads), 9.0))
    spec = grid(fig, 3, len(loads))
    axes = fig.subplots(3, len(loads), sharex=True, squeeze=False, gridspec_kw=spec)
    for j, load in enumerate(loads):
        plot_contrast_error(result, load, ax=axes[0, j])
        plot_contrast_energy(result, load, ax=axes[1, j])
        plot_contrast_fb_share(result, load, ax=axes[2, j])
        axes[0, j].set_title(f"{load:g} kg")
    axes[0, 0].legend(fontsize="small")
    return fig


def make_contrast_figures(
    result: Any,
    out_dir: str | Path,
    *,
    formats: str | Sequence[str] = ("png",),
    dpi: float = 110.0,
) -> list[Path]:
    """Write the contrast figure (``contrasts.<format>``) into ``out_dir``; return the paths.

    Each file is written under a temporary name and renamed when complete
    (:func:`tacitarm._io.atomic_path`).

    Parameters
    ----------
    result : Any
        From :func:`tacitarm.experiments.contrasts.contrasts`.
    out_dir : str or path-like
        Created when missing.
    formats : str or sequence of str
        Any of :data:`CONTRAST_FORMATS`.
    dpi : float
        Resolution of raster formats [dots per inch].
    """
    formats = figure_formats(formats, CONTRAST_FORMATS)
    dpi = v.real("dpi", dpi, positive=True)
    paths = save_figure(contrast_figure(result), figure_folder(out_dir), "contrasts", formats, dpi)
    return paths
