"""Figures laid out at fixed margins, measured in inches.

matplotlib's constrained layout measures every tick label, title and legend
of every panel before it draws; for the paper's figures that was more than
half of the drawing time (Figs. 3-9 as PNG, one after another on the
project's 2-core machine: 8.35 s with it, 3.73 s at fixed margins). The
figures of :mod:`tacitarm.reporting.figures` and of the studies are laid out
here instead, each at margins chosen for its labels; a test draws every one
and checks that no panel's frame, title, axes, legend or text overlaps
another panel's or leaves the figure.
"""

from __future__ import annotations

from typing import Any

__all__ = ["MARGINS", "grid", "panels"]

#: Default margins [inch]: left, right, bottom, top, between columns, between rows.
#: Room for tick labels and a two-line axis label on the left, a one-line title
#: above each panel, tick labels and an axis label below it.
MARGINS = (0.95, 0.25, 0.55, 0.35, 0.9, 0.75)


def grid(fig: Any, rows: int, cols: int, margins=MARGINS) -> dict[str, float]:
    """The grid keywords of ``rows`` by ``cols`` panels of ``fig`` at ``margins`` [inch].

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        Its size [inch] converts the margins into matplotlib's fractions.
    rows, cols : int
        The grid's panels.
    margins : tuple of 6 float
        As :data:`MARGINS` [inch].

    Returns
    -------
    dict
        ``left``, ``right``, ``bottom``, ``top``, ``wspace`` and ``hspace``, for
        ``gridspec_kw`` of ``Figure.subplots`` or ``Figure.subplot_mosaic``.
    """
    left, right, bottom, top, wspace, hspace = margins
    w, h = fig.get_size_inches()
    width = (w - left - right - wspace * (cols - 1)) / cols  # of a panel [inch]
    height = (h - bottom - top - hspace * (rows - 1)) / rows
    return {
        "left": left / w,
        "right": 1.0 - right / w,
        "bottom": bottom / h,
        "top": 1.0 - top / h,
        "wspace": wspace / width,  # matplotlib's are fractions of a panel's width and height
        "hspace": hspace / height,
    }


def panels(rows: int, cols: int, size: tuple[float, float], margins=MARGINS) -> tuple[Any, Any]:
    """A new figure of ``size`` [inch] and its ``rows`` by ``cols`` axes (a 2-D array).

    Parameters
    ----------
    rows, cols : int
        The grid's panels.
    size : tuple of 2 float
        Width and height [inch].
    margins : tuple of 6 float
        As :data:`MARGINS` [inch].
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    axes = fig.subplots(rows, cols, squeeze=False, gridspec_kw=grid(fig, rows, cols, margins))
    return fig, axes
