"""Heat maps of the stability atlas. Each function takes ``ax=`` and returns what it drew.

The maps are drawn on a grid of cell centres ``x`` (columns) by ``y`` (rows)
with :meth:`~matplotlib.axes.Axes.pcolormesh`; cell edges are midway between
centres (geometric midpoints on a log axis). The paper's operating point is
marked with a white-edged star.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes

from tacitarm import _validation as v

__all__ = [
    "CLASS_COLOURS",
    "class_map",
    "mark_point",
    "metric_map",
    "radius_map",
]

#: Colour of each class in :func:`class_map`.
CLASS_COLOURS = {
    "converged": "#2ca02c",
    "slow": "#bcbd22",
    "unsettled": "#ff7f0e",
    "out_of_reach": "#9467bd",
    "diverged": "#d62728",
    "invalid": "#7f7f7f",
}


def _ax(ax: Any) -> Axes:
    from matplotlib.axes import Axes

    if ax is None:
        import matplotlib.pyplot as plt

        return plt.gca()
    if not isinstance(ax, Axes):
        raise v.ParameterError(f"ax must be a matplotlib Axes or None, got {type(ax).__name__}")
    return ax


def _edges(c: np.ndarray, log: bool) -> np.ndarray:
    c = np.asarray(c, dtype=float)
    if c.ndim != 1 or c.size < 1:
        raise v.ParameterError(f"grid centres must be a 1-D array of >= 1 values, got {c!r}")
    if c.size == 1:
        return np.array([c[0] * 0.9, c[0] * 1.1]) if log else np.array([c[0] - 0.5, c[0] + 0.5])
    u = np.log(c) if log else c
    mid = 0.5 * (u[1:] + u[:-1])
    e = np.concatenate([[u[0] - (mid[0] - u[0])], mid, [u[-1] + (u[-1] - mid[-1])]])
    return np.exp(e) if log else e


def _grid(x, y, values, what: str):
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    z = np.asarray(values)
    if z.shape != (y.size, x.size):
        raise v.ParameterError(
            f"{what} must have shape (len(y), len(x)) = ({y.size}, {x.size}), got {z.shape}"
        )
    return x, y, z


def mark_point(ax: Axes, point: Sequence[float] | None, label: str = "paper (k 20, C 0.15)"):
    """Mark ``point`` = (x, y) on ``ax`` with a star; return the artist (or ``None``)."""
    if point is None:
        return None
    (line,) = ax.plot(
        [point[0]],
        [point[1]],
        marker="*",
        markersize=14,
        color="k",
        markeredgecolor="w",
        linestyle="none",
        label=label,
        zorder=5,
    )
    return line


def metric_map(
    x,
    y,
    values,
    *,
    ax: Axes | None = None,
    title: str = "",
    xlabel: str = "k [N/m]",
    ylabel: str = "C [1/s]",
    cbar_label: str = "",
    log_x: bool = False,
    log_y: bool = True,
    log_values: bool = False,
    cmap: str = "viridis",
    mark: Sequence[float] | None = (20.0, 0.15),
    mark_label: str = "paper (k 20, C 0.15)",
):
    """A heat map of ``values`` (NaN cells left blank, shown grey).

    Parameters
    ----------
    x, y : array_like
        Cell centres of the columns and the rows (for example k [N/m] and C [1/s]).
    values : array_like, shape (len(y), len(x))
        The metric per cell (NaN where it is not defined, e.g. not converged).
    ax : Axes, optional
        Where to draw (default: the current axes).
    title, xlabel, ylabel, cbar_label : str
        Labels.
    log_x, log_y : bool
        Log axes.
    log_values : bool
        Log colour scale (for errors and energies spanning decades).
    cmap : str
        Colour map.
    mark : (float, float), optional
        The point to mark (the paper's operating point); ``None`` for none.
    mark_label : str
        Its legend label.

    Returns
    -------
    dict
        ``{"mesh": QuadMesh, "colorbar": Colorbar, "mark": Line2D or None}``.
    """
    from matplotlib.colors import LogNorm

    ax = _ax(ax)
    x, y, z = _grid(x, y, values, "values")
    z = np.ma.masked_invalid(np.asarray(z, dtype=float))
    norm = None
    if log_values and z.count() and float(z.min()) > 0:
        norm = LogNorm(vmin=float(z.min()), vmax=float(z.max()))
    ax.set_facecolor("#dddddd")
    mesh = ax.pcolormesh(_edges(x, log_x), _edges(y, log_y), z, cmap=cmap, norm=norm)
    if log_x:
        ax.set_xscale("log")
    if log_y:
        ax.set_yscale("log")
    cb = ax.figure.colorbar(mesh, ax=ax, label=cbar_label)
    star = mark_point(ax, mark, mark_label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    return {"mesh": mesh, "colorbar": cb, "mark": star}


def class_map(
    x,
    y,
    classes,
    *,
    ax: Axes | None = None,
    title: str = "class",
    xlabel: str = "k [N/m]",
    ylabel: str = "C [1/s]",
    log_x: bool = False,
    log_y: bool = True,
    mark: Sequence[float] | None = (20.0, 0.15),
    mark_label: str = "paper (k 20, C 0.15)",
    legend: bool = True,
):
    """A map of run classes (:data:`CLASS_COLOURS`).

    Parameters
    ----------
    x, y : array_like
        Cell centres.
    classes : array_like of str, shape (len(y), len(x))
        The class per cell.
    ax, title, xlabel, ylabel, log_x, log_y, mark, mark_label
        As for :func:`metric_map`.
    legend : bool
        Draw a legend of the classes present.

    Returns
    -------
    dict
        ``{"mesh": QuadMesh, "mark": Line2D or None, "legend": Legend or None}``.
    """
    from matplotlib.colors import BoundaryNorm, ListedColormap

    ax = _ax(ax)
    x, y, z = _grid(x, y, classes, "classes")
    names = list(CLASS_COLOURS)
    unknown = sorted({str(c) for c in z.ravel()} - set(names))
    if unknown:
        raise v.ParameterError(f"classes must be among {names}, got {unknown}")
    codes = np.vectorize(names.index, otypes=[float])(z.astype(str))
    cmap = ListedColormap([CLASS_COLOURS[n] for n in names])
    norm = BoundaryNorm(np.arange(len(names) + 1) - 0.5, len(names))
    mesh = ax.pcolormesh(_edges(x, log_x), _edges(y, log_y), codes, cmap=cmap, norm=norm)
    if log_x:
        ax.set_xscale("log")
    if log_y:
        ax.set_yscale("log")
    star = mark_point(ax, mark, mark_label)
    leg = None
    if legend:
        from matplotlib.patches import Patch

        present = [n for n in names if np.any(z == n)]
        handles = [Patch(color=CLASS_COLOURS[n], label=n) for n in present]
        if star is not None:
            handles.append(star)
        leg = ax.legend(handles=handles, fontsize="small", loc="upper right", framealpha=0.85)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    return {"mesh": mesh, "mark": star, "legend": leg}


def radius_map(
    x,
    y,
    radius,
    *,
    ax: Axes | None = None,
    closed=None,
    title: str = "Floquet spectral radius",
    xlabel: str = "k [N/m]",
    ylabel: str = "C [1/s]",
    log_x: bool = False,
    log_y: bool = True,
    mark: Sequence[float] | None = (20.0, 0.15),
    mark_label: str = "paper (k 20, C 0.15)",
):
    """A map of the Floquet spectral radius, diverging at 1, with the contour radius = 1.

    Parameters
    ----------
    x, y : array_like
        Cell centres (the Floquet sub-grid).
    radius : array_like, shape (len(y), len(x))
        Spectral radius per cell [-] (NaN: not computed).
    closed : array_like of bool, optional
        Where the periodic orbit closed; cells without an orbit are hatched.
    ax, title, xlabel, ylabel, log_x, log_y, mark, mark_label
        As for :func:`metric_map`.

    Returns
    -------
    dict
        ``{"mesh", "colorbar", "contour" (or None), "hatch" (or None), "mark"}``.
    """
    ax = _ax(ax)
    x, y, z = _grid(x, y, radius, "radius")
    z = np.asarray(z, dtype=float)
    # log10 of the radius, clipped, so that 1 sits at the centre of a diverging map
    with np.errstate(divide="ignore", invalid="ignore"):
        lz = np.clip(np.log10(z), -1.0, 1.0)
    ax.set_facecolor("#dddddd")
    mesh = ax.pcolormesh(
        _edges(x, log_x),
        _edges(y, log_y),
        np.ma.masked_invalid(lz),
        cmap="RdBu_r",
        vmin=-1.0,
        vmax=1.0,
    )
    if log_x:
        ax.set_xscale("log")
    if log_y:
        ax.set_yscale("log")
    cb = ax.figure.colorbar(mesh, ax=ax, label="log10 spectral radius (clipped to ±1)")
    contour = None
    if x.size > 1 and y.size > 1 and np.isfinite(lz).sum() > 3:
        filled = np.where(np.isfinite(lz), lz, 1.0)
        if filled.min() < 0.0 < filled.max():
            contour = ax.contour(x, y, filled, levels=[0.0], colors="k", linewidths=1.5)
    hatch = None
    if closed is not None:
        c = np.asarray(closed, dtype=bool)
        if c.shape != z.shape:
            raise v.ParameterError(f"closed must have shape {z.shape}, got {c.shape}")
        if (~c).any():
            hatch = ax.pcolor(
                _edges(x, log_x),
                _edges(y, log_y),
                np.ma.masked_where(c, np.ones_like(z)),
                hatch="//",
                alpha=0.0,
            )
    star = mark_point(ax, mark, mark_label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    return {"mesh": mesh, "colorbar": cb, "contour": contour, "hatch": hatch, "mark": star}
