"""Figures to files: the one writer of every figure the package saves.

The figure builders of :mod:`tacitarm.plots` return matplotlib figures; the
functions that save a set of them into a folder check their arguments here
(:func:`figure_formats`, :func:`figure_folder`) and write each file here
(:func:`save_figure`): under a temporary name beside its final one, renamed
when complete (:func:`tacitarm._io.atomic_path`), so an interrupted call
leaves no partial figure under a final name.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tacitarm import _validation as v
from tacitarm._io import atomic_path

__all__ = ["FIGURE_FORMATS", "figure_folder", "figure_formats", "save_figure"]

#: The formats a figure can be written in.
FIGURE_FORMATS = ("png", "pdf", "svg")


def figure_formats(
    formats: str | Sequence[str], allowed: Sequence[str] = FIGURE_FORMATS
) -> tuple[str, ...]:
    """``formats`` as a tuple of names, each one of ``allowed``, at least one.

    Parameters
    ----------
    formats : str or sequence of str
        One format (``"png"``) or several.
    allowed : sequence of str
        The formats the caller can write (default :data:`FIGURE_FORMATS`).

    Raises
    ------
    tacitarm.ParameterError
        For a format not allowed (named, with the allowed ones), or none at all.
    """
    if isinstance(formats, str):
        formats = (formats,)
    out = tuple(v.choice("format", f, tuple(allowed)) for f in formats)
    if not out:
        raise v.ParameterError(f"formats must name at least one of {list(allowed)}, got ()")
    return out


def figure_folder(out_dir: str | Path) -> Path:
    """The folder ``out_dir``, created when missing.

    Raises
    ------
    tacitarm.ParameterError
        If ``out_dir`` is an existing file.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise v.ParameterError(f"out_dir must be a folder, got the file {str(out)!r}")
    out.mkdir(parents=True, exist_ok=True)
    return out


def save_figure(
    fig: Any, folder: Path, stem: str, formats: Sequence[str], dpi: float | None = None
) -> list[Path]:
    """Write ``fig`` as ``folder/stem.<format>`` for each format; return the paths in order.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    folder : pathlib.Path
        An existing folder (:func:`figure_folder`).
    stem : str
        The file name without its suffix.
    formats : sequence of str
        Checked formats (:func:`figure_formats`).
    dpi : float, optional
        Resolution of raster formats [dots per inch], > 0; matplotlib's
        figure setting when ``None``.
    """
    if dpi is not None:
        dpi = v.real("dpi", dpi, positive=True)
    paths = []
    for fmt in formats:
        path = folder / f"{stem}.{fmt}"
        with atomic_path(path) as tmp:
            if dpi is None:
                fig.savefig(tmp, format=fmt)
            else:
                fig.savefig(tmp, format=fmt, dpi=dpi)
        paths.append(path)
    return paths
