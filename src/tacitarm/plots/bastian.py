"""Figures of the interaction-torque analysis and of the cerebellar patient.

Each plot function takes ``ax=`` (a matplotlib Axes, or ``None`` for the
current one) and returns what it drew. :func:`make_cerebellar_figures` draws
the whole set for a :class:`~tacitarm.experiments.cerebellar.CerebellarResult`
and writes each file atomically.

Torques follow :mod:`tacitarm.analysis.torques` (Bastian's sign:
``net = muscle + interaction + gravity``), drawn as Bastian et al. (1996)
show them: the four torques of one joint against time over one cycle.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

from tacitarm import _validation as v
from tacitarm.analysis.torques import TorqueDecomposition, decompose_torques, last_cycle_rows
from tacitarm.plots._files import FIGURE_FORMATS, figure_folder, figure_formats, save_figure
from tacitarm.plots._layout import panels
from tacitarm.result import SimulationResult

__all__ = [
    "CEREBELLAR_FIGURES",
    "FIGURE_FORMATS",
    "IMPAIRMENT_MEASURES",
    "TORQUE_STYLES",
    "make_cerebellar_figures",
    "plot_bastian_torques",
    "plot_cerebellar_torques",
    "plot_impairment",
    "plot_impairment_cycles",
    "plot_impairment_paths",
    "plot_torques",
]


#: Colour and line style of each torque part.
TORQUE_STYLES: dict[str, dict[str, Any]] = {
    "net": {"color": "black", "linestyle": "-", "label": "net"},
    "interaction": {"color": "tab:red", "linestyle": "-", "label": "interaction"},
    "gravity": {"color": "tab:green", "linestyle": "-", "label": "gravitational"},
    "muscle": {"color": "tab:blue", "linestyle": "-", "label": "muscle (FB + FF)"},
    "feedforward": {"color": "tab:blue", "linestyle": ":", "label": "of which FF"},
    "external": {"color": "tab:purple", "linestyle": "--", "label": "field"},
    "noise": {"color": "0.5", "linestyle": "-", "linewidth": 0.6, "label": "motor noise"},
}

#: Measures of a cerebellar row :func:`plot_impairment` can draw: key -> (label, factor).
#: Keys ending in ``_J`` take a ``joint``.
IMPAIRMENT_MEASURES: dict[str, tuple[str, float]] = {
    "error_rms_m": ("RMS error [mm]", 1e3),
    "energy_j": ("energy [J]", 1.0),
    "share_ff": ("FF share [%]", 100.0),
    "path_deviation": ("max deviation / line length [%]", 100.0),
    "path_length_ratio": ("hand / target path length [-]", 1.0),
    "path_straightness": ("hand path straightness [-]", 1.0),
    "correlation": ("shoulder-elbow correlation [-]", 1.0),
    "se_angle_explained": ("PC1 shoulder-elbow angles [-]", 1.0),
    "angle_explained": ("PC1 joint angles [-]", 1.0),
    "torque_explained": ("PC1 joint torques [-]", 1.0),
    "interaction_rms_J_nm": ("interaction RMS [N m]", 1.0),
    "net_rms_J_nm": ("net RMS [N m]", 1.0),
    "muscle_vs_interaction_corr_J": ("corr(muscle, -interaction) [-]", 1.0),
    "muscle_vs_interaction_slope_J": ("slope of muscle on -interaction [-]", 1.0),
    "ff_oscillation_rms_J_nm": ("FF within-cycle RMS [N m]", 1.0),
    "ff_mean_J_nm": ("FF mean [N m]", 1.0),
}


def _ax(ax: Any, field: str = "ax") -> Axes:
    from matplotlib.axes import Axes

    if ax is None:
        import matplotlib.pyplot as plt

        return plt.gca()
    if not isinstance(ax, Axes):
        raise v.ParameterError(
            f"{field} must be a matplotlib Axes or None, got {type(ax).__name__}"
        )
    return ax


def _decomposition(source: SimulationResult | TorqueDecomposition) -> TorqueDecomposition:
    if isinstance(source, TorqueDecomposition):
        return source
    if isinstance(source, SimulationResult):
        return decompose_torques(source).rows(*last_cycle_rows(source))
    raise v.ParameterError(
        f"source must be a SimulationResult or a TorqueDecomposition, got {type(source).__name__}"
    )


def _draw_parts(
    ax: Axes, t: np.ndarray, parts: Mapping[str, np.ndarray], title: str | None
) -> dict[str, Line2D]:
    lines: dict[str, Line2D] = {}
    for name, y in parts.items():
        (lines[name],) = ax.plot(t, y, **{"linewidth": 1.2, **TORQUE_STYLES[name]})
    ax.axhline(0.0, color="0.7", linewidth=0.6, zorder=0)
    ax.set_xlabel("time in cycle [s]")
    ax.set_ylabel("torque [N m]")
    if title:
        ax.set_title(title)
    return lines


def plot_torques(
    source: SimulationResult | TorqueDecomposition,
    joint: int | str = "shoulder",
    ax: Axes | None = None,
    *,
    feedforward: bool = True,
    title: str | None = None,
) -> dict[str, Line2D]:
    """The four torques of one joint over a cycle: net, interaction, gravitational, muscle.

    Parameters
    ----------
    source : SimulationResult or TorqueDecomposition
        A run (its last whole cycle is drawn) or a decomposition (all its rows).
    joint : int or str
        The joint, by index or name.
    ax : Axes, optional
    feedforward : bool
        Also draw the feedforward part of the muscle torque (dotted).
    title : str, optional
        Defaults to the joint's name.

    Returns
    -------
    dict of str to Line2D
        The lines drawn, by part.
    """
    ax = _ax(ax)
    dec = _decomposition(source)
    i = dec.joint(joint)
    parts = dict(dec.parts(i))
    if feedforward:
        parts["feedforward"] = dec.muscle_ff[:, i]
    t = dec.t - dec.t[0]
    return _draw_parts(ax, t, parts, dec.joint_names[i] if title is None else title)


def _axes_grid(ax: Any, rows: int, cols: int) -> np.ndarray:
    from matplotlib.axes import Axes

    if ax is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(rows, cols, squeeze=False, figsize=(4.5 * cols, 3.2 * rows))
        return axes
    arr = np.asarray(ax, dtype=object).reshape(-1)
    if arr.size != rows * cols or not all(isinstance(a, Axes) for a in arr):
        raise v.ParameterError(
            f"ax must be {rows} x {cols} matplotlib Axes or None, got {arr.size} object(s)"
        )
    return arr.reshape(rows, cols)


def plot_bastian_torques(
    sources: Mapping[str, SimulationResult | TorqueDecomposition],
    joints: Sequence[int | str] = ("shoulder", "elbow"),
    ax: Any = None,
) -> dict[tuple[str, str], dict[str, Line2D]]:
    """Bastian's figure: one row per run (e.g. PD and tacit), one column per joint.

    Parameters
    ----------
    sources : mapping of str to SimulationResult or TorqueDecomposition
        Label -> run (its last whole cycle) or decomposition.
    joints : sequence of int or str
        Columns.
    ax : array of Axes, optional
        ``len(sources) x len(joints)`` Axes; a new figure when ``None``.

    Returns
    -------
    dict
        ``(label, joint name) -> {part: Line2D}``.
    """
    if not isinstance(sources, Mapping) or not sources:
        raise v.ParameterError("sources must be a non-empty mapping of label -> run")
    axes = _axes_grid(ax, len(sources), len(joints))
    out: dict[tuple[str, str], dict[str, Line2D]] = {}
    for r, (label, src) in enumerate(sources.items()):
        dec = _decomposition(src)
        for c, joint in enumerate(joints):
            name = dec.joint_names[dec.joint(joint)]
            out[(label, name)] = plot_torques(dec, joint, axes[r, c], title=f"{label}: {name}")
    axes[0, 0].legend(fontsize="small", loc="best")
    return out


# --- the impairment scale ------------------------------------------------------------------
def _result(result: Any):

    # the plots take data: any object with the impairment scale's levels and per-cycle
    # series (what tacitarm.experiments.cerebellar.cerebellar returns) is drawn
    if not all(hasattr(result, a) for a in ("levels", "cycles")):
        raise v.ParameterError(
            "result must be what tacitarm.experiments.cerebellar.cerebellar returns (a "
            f"CerebellarResult, with levels and cycles), got {type(result).__name__}"
        )
    return result


def _measure_key(measure: str, joint: str | None, joint_names: Sequence[str]) -> tuple[str, str]:
    measure = v.choice("measure", measure, tuple(IMPAIRMENT_MEASURES))
    label, _ = IMPAIRMENT_MEASURES[measure]
    if "_J" in measure:
        if joint is None:
            raise v.ParameterError(
                f"measure {measure!r} needs a joint, one of {list(joint_names)}"
            )
        joint = v.choice("joint", joint, tuple(joint_names))
        return measure.replace("_J", f"_{joint}"), f"{joint} {label}"
    return measure, label


def plot_impairment(
    result: Any,
    measure: str = "path_deviation",
    ax: Axes | None = None,
    *,
    joint: str | None = None,
    **style: Any,
) -> Line2D:
    """One measure of the last cycle against the learning level ``C / C_paper``.

    Parameters
    ----------
    result : CerebellarResult
    measure : str
        A key of :data:`IMPAIRMENT_MEASURES`.
    ax : Axes, optional
    joint : str, optional
        The joint, for the per-joint measures (``"shoulder"`` or ``"elbow"``).
    style
        Passed to ``Axes.plot``.

    Returns
    -------
    Line2D
    """
    res = _result(result)
    ax = _ax(ax)
    key, label = _measure_key(measure, joint, res.joint_names)
    factor = IMPAIRMENT_MEASURES[measure][1]
    y = np.array([np.nan if r.get(key) is None else r[key] for r in res.rows], dtype=float)
    order = np.argsort(res.levels)
    style = {"marker": "o", "markersize": 4, **style}
    (line,) = ax.plot(res.levels[order], factor * y[order], **style)
    ax.set_xlabel("learning level C / C_paper [-] (0: feedback only)")
    ax.set_ylabel(label)
    ax.set_xlim(-0.05, 1.05)
    return line


def _level_colours(levels: np.ndarray):
    import matplotlib

    cmap = matplotlib.colormaps["viridis"]
    return [cmap(float(s)) for s in levels]


def plot_impairment_paths(result: Any, ax: Axes | None = None) -> list[Line2D]:
    """The hand's path over the last cycle of every level, coloured by level, and the target line.

    Returns
    -------
    list of Line2D
        The target line first, then one path per level.
    """
    res = _result(result)
    ax = _ax(ax)
    (line,) = ax.plot(
        res.line[:, 0], res.line[:, 1], color="0.3", linewidth=2.5, alpha=0.5, label="target line"
    )
    drawn = [line]
    for s, path, colour in zip(res.levels, res.paths, _level_colours(res.levels), strict=True):
        (p,) = ax.plot(path[:, 0], path[:, 1], color=colour, linewidth=1.0, label=f"{s:.2f}")
        drawn.append(p)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("hand paths, last cycle (colour: C / C_paper)")
    return drawn


def plot_impairment_cycles(
    result: Any, measure: str = "error_rms", ax: Axes | None = None
) -> list[Line2D]:
    """A per-cycle series against time for every level (learning curves), coloured by level.

    Parameters
    ----------
    result : CerebellarResult
    measure : str
        A key of :attr:`CerebellarResult.cycles`
        (:data:`~tacitarm.experiments.cerebellar.PER_CYCLE`).
    ax : Axes, optional

    Returns
    -------
    list of Line2D
        One line per level.
    """

    res = _result(result)
    ax = _ax(ax)
    measure = v.choice("measure", measure, tuple(res.cycles))
    key = {"error_rms": "error_rms_m", "energy": "energy_j"}.get(measure, measure)
    label, factor = IMPAIRMENT_MEASURES[key]
    lines = []
    for s, y, colour in zip(
        res.levels, res.cycles[measure], _level_colours(res.levels), strict=True
    ):
        (line,) = ax.plot(res.t_end, factor * y, color=colour, linewidth=1.0, label=f"{s:.2f}")
        lines.append(line)
    ax.set_xlabel("end of cycle [s]")
    ax.set_ylabel(label)
    return lines


def plot_cerebellar_torques(
    result: Any,
    levels: Sequence[float] | None = None,
    joints: Sequence[str] = ("shoulder", "elbow"),
    ax: Any = None,
) -> dict[tuple[float, str], dict[str, Line2D]]:
    """Bastian's torque figure from a cerebellar result: one row per level, one column per joint.

    Parameters
    ----------
    result : CerebellarResult
    levels : sequence of float, optional
        Levels to draw; by default the healthiest and the most impaired run
        (1 and 0: tacit learning and feedback only).
    joints : sequence of str
    ax : array of Axes, optional
        ``len(levels) x len(joints)`` Axes; a new figure when ``None``.

    Returns
    -------
    dict
        ``(level, joint) -> {part: Line2D}``.
    """
    res = _result(result)
    if levels is None:
        levels = (float(res.levels.max()), float(res.levels.min()))
        if levels[0] == levels[1]:
            levels = levels[:1]
    axes = _axes_grid(ax, len(levels), len(joints))
    out: dict[tuple[float, str], dict[str, Line2D]] = {}
    for r, level in enumerate(levels):
        k = res.index(level)
        row = res.rows[k]
        who = "feedback only" if row["controller"] == "pd" else "tacit"
        for c, joint in enumerate(joints):
            i = res.joint_names.index(v.choice("joint", joint, res.joint_names))
            parts = {
                name: res.torques[name][k, :, i] for name in TORQUE_STYLES if name in res.torques
            }
            out[(float(level), joint)] = _draw_parts(
                axes[r, c], res.t_cycle, parts, f"C/C_paper {level:g} ({who}): {joint}"
            )
    axes[0, 0].legend(fontsize="small", loc="best")
    return out


# --- files ------------------------------------------------------------------------------------
_SCALE_PANELS: tuple[tuple[str, str | None], ...] = (
    ("error_rms_m", None),
    ("path_deviation", None),
    ("path_length_ratio", None),
    ("correlation", None),
    ("se_angle_explained", None),
    ("torque_explained", None),
    ("interaction_rms_J_nm", "shoulder"),
    ("muscle_vs_interaction_corr_J", "shoulder"),
    ("ff_mean_J_nm", "shoulder"),
)


def _figure_scale(res) -> Figure:
    fig, grid_axes = panels(3, 3, (12.0, 9.0), (0.85, 0.2, 0.55, 0.7, 0.85, 0.75))
    axes = grid_axes.ravel()
    for ax, (measure, joint) in zip(axes, _SCALE_PANELS, strict=True):
        if joint is None:
            plot_impairment(res, measure, ax)
        else:
            for j, colour in zip(("shoulder", "elbow"), ("tab:red", "tab:green"), strict=True):
                plot_impairment(res, measure, ax, joint=j, color=colour, label=j)
            ax.set_ylabel(IMPAIRMENT_MEASURES[measure][0])
            ax.legend(fontsize="small")
        if measure == "ff_mean_J_nm":
            hold = [r.get("gravity_hold_shoulder_nm") for r in res.rows]
            order = np.argsort(res.levels)
            ax.plot(
                res.levels[order],
                np.array(hold, dtype=float)[order],
                color="0.5",
                linestyle="--",
                label="gravity hold, shoulder",
            )
            ax.legend(fontsize="small")
    fig.suptitle(
        f"The cerebellar patient: last cycle of {res.settings['duration_s']:g} s at "
        f"{res.settings['load_kg']:g} kg"
    )
    return fig


def _figure_paths(res) -> Figure:
    fig, grid_axes = panels(1, 1, (6.0, 6.0))
    ax = grid_axes[0, 0]
    plot_impairment_paths(res, ax)
    ax.legend(fontsize="x-small", title="C / C_paper", ncols=2)
    return fig


def _figure_learning(res) -> Figure:
    fig, grid_axes = panels(2, 2, (10.0, 7.0))
    axes = grid_axes.ravel()
    for ax, measure in zip(
        axes, ("error_rms", "path_deviation", "correlation", "se_angle_explained"), strict=True
    ):
        plot_impairment_cycles(res, measure, ax)
    axes[0].legend(fontsize="x-small", title="C / C_paper", ncols=2)
    return fig


def _figure_synergy(res) -> Figure:
    """Synergy beyond one correlation: the first principal component's share per cycle."""
    fig, grid_axes = panels(1, 3, (10.0, 3.6))
    axes = grid_axes[0]
    for ax, measure in zip(
        axes, ("se_angle_explained", "angle_explained", "torque_explained"), strict=True
    ):
        plot_impairment_cycles(res, measure, ax)
        ax.set_ylim(0.0, 1.02)
    axes[0].legend(fontsize="x-small", title="C / C_paper", ncols=2)
    return fig


def _figure_torques(res) -> Figure:
    levels = (float(res.levels.max()), float(res.levels.min()))
    levels = levels[:1] if levels[0] == levels[1] else levels
    fig, axes = panels(len(levels), 2, (10.0, 3.4 * len(levels)))
    plot_cerebellar_torques(res, levels, ax=axes)
    return fig


#: Figure name -> builder.
CEREBELLAR_FIGURES = {
    "cerebellar_torques": _figure_torques,
    "cerebellar_scale": _figure_scale,
    "cerebellar_paths": _figure_paths,
    "cerebellar_learning": _figure_learning,
    "cerebellar_synergy": _figure_synergy,
}


def make_cerebellar_figures(
    result: Any,
    out_dir: str | Path,
    *,
    formats: str | Sequence[str] = ("png",),
    dpi: float = 110.0,
) -> dict[str, list[Path]]:
    """Draw the cerebellar figures into ``out_dir``; return ``name -> [paths]``.

    The figures: ``cerebellar_torques`` (Bastian's four torques at shoulder
    and elbow over the last cycle, tacit learning above and feedback only
    below), ``cerebellar_scale`` (Bastian's measures against the learning
    level), ``cerebellar_paths`` (the hand paths), ``cerebellar_synergy`` (the
    first principal component's share of the joint angles and torques per cycle) and
    ``cerebellar_learning``
    (per-cycle learning curves). Every file is written under a temporary name
    and renamed when complete.

    Parameters
    ----------
    result : CerebellarResult
    out_dir : str or path-like
        Created when missing.
    formats : str or sequence of str
        Any of :data:`FIGURE_FORMATS`.
    dpi : float
        Resolution of raster formats [dots per inch].
    """
    res = _result(result)
    formats = figure_formats(formats)
    dpi = v.real("dpi", dpi, positive=True)
    out = figure_folder(out_dir)
    paths: dict[str, list[Path]] = {}
    for name, build in CEREBELLAR_FIGURES.items():
        paths[name] = save_figure(build(res), out, name, formats, dpi)
    return paths
