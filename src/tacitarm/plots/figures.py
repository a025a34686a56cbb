"""Plot functions for results and metrics. Each takes ``ax=`` and returns what it drew.

Nothing here simulates: the functions read :class:`SimulationResult` and
:class:`CycleMetrics` objects. Colours follow the paper: the ``cool`` colour
map for PD, ``jet`` for tacit learning, both mapping time [s]. Joint names
come from the run's arm (``result.arm.joint_names``) and controller gains
from the run's controller description (``result.controller["gains"]``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

from tacitarm import _validation as v
from tacitarm.metrics.cycles import CycleMetrics
from tacitarm.result import SimulationResult

__all__ = [
    "DRAW_RATE",
    "energy_unit",
    "plot_cycle_metrics",
    "plot_endpoint_trajectory",
    "plot_feedback_integral",
    "plot_feedback_integral_cycles",
    "plot_joint_pair",
    "plot_phase_portrait",
    "time_colormap",
]

#: Samples kept per second of simulated time when drawing long runs [1/s].
DRAW_RATE = 50.0
#: Samples kept per second within a cycle when cycles are overlaid [1/s].
_CYCLE_DRAW_RATE = 200.0
#: The paper's joint colours (Fig. 7 bottom): red shoulder, green elbow, blue wrist.
_JOINT_COLOURS = ("tab:red", "tab:green", "tab:blue", "tab:purple", "tab:brown", "tab:olive")


def time_colormap(result: SimulationResult) -> str:
    """The paper's colour map for a run: ``"jet"`` for tacit learning, ``"cool"`` otherwise."""
    return "jet" if result.controller.get("learning") else "cool"


def energy_unit(reading: str) -> str:
    """Unit of an energy reading (see :mod:`tacitarm.metrics.cycles`): ``"J"`` or ``"N² m² s"``."""
    return "N² m² s" if reading == "torque_squared" else "J"


# --- helpers ---------------------------------------------------------------------------
def _ax(ax: Any, field: str = "ax") -> Axes:
    from matplotlib.axes import Axes

    if ax is None:
        import matplotlib.pyplot as plt

        return plt.gca()
    if not isinstance(ax, Axes):
        raise v.ParameterError(
            f"{field} must be a matplotlib Axes or None, got {type(ax).__name__} {v._fmt(ax)}"
        )
    return ax


def _axes_seq(ax: Any, count: int, what: str) -> list[Axes]:
    """``ax`` as a list of ``count`` Axes (a new figure when ``None``)."""
    from matplotlib.axes import Axes

    if ax is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(count, 1, sharex=True, figsize=(6.5, 7.5), layout="constrained")
        return list(np.ravel(axes))
    if isinstance(ax, Axes):
        items: list[Any] = [ax]
    else:
        try:
            items = list(np.ravel(np.asarray(ax, dtype=object)))
        except TypeError:
            items = [ax]
    if len(items) != count or not all(isinstance(a, Axes) for a in items):
        raise v.ParameterError(
            f"ax must be a sequence of {count} matplotlib Axes ({what}), got {v._fmt(ax)}"
        )
    return items


def _joint(result: SimulationResult, joint: Any) -> int:
    n = result.n_joints
    j = v.integer("joint", joint)
    if not 0 <= j < n:
        raise v.ParameterError(f"joint must be in [0, {n - 1}], got {joint!r}")
    return j


def _gains(result: SimulationResult) -> Mapping[str, Any] | None:
    ctrl = result.controller
    gains = ctrl.get("gains") if isinstance(ctrl, Mapping) else None
    return gains if isinstance(gains, Mapping) else None


def _per_joint(value: Any, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(value, dtype=float), (n,))


def _gain_C(result: SimulationResult, joint: int, gain: float | None) -> float:
    """The learning gain C of ``joint`` [1/s]: ``gain`` when given, else the result's."""
    if gain is not None:
        return v.real("gain (C) [1/s]", gain)
    gains = _gains(result)
    if gains is None or gains.get("C") is None:
        kind = result.controller.get("kind") if isinstance(result.controller, Mapping) else None
        keys = sorted(gains) if gains is not None else sorted(result.controller or {})
        raise v.ParameterError(
            f"result.controller['gains']['C'] must hold the learning gain C [1/s], but the "
            f"controller description (kind {kind!r}) has only the keys {keys}; pass gain=C [1/s]"
        )
    return float(_per_joint(gains["C"], result.n_joints)[joint])


def _neutral(result: SimulationResult, neutral: bool | float | Sequence[float] | None):
    """Neutral joint angles [rad] to mark, or ``None`` (nothing to mark)."""
    if neutral is None or neutral is False:
        return None
    n = result.n_joints
    if neutral is True:
        gains = _gains(result)
        if gains is None or gains.get("neutral") is None:
            return None
        return _per_joint(gains["neutral"], n)
    return np.asarray(v.vector("neutral [rad]", _per_joint(neutral, n), length=n))


def _every(result: SimulationResult, rate: float = DRAW_RATE) -> int:
    return max(1, round(1.0 / (rate * result.dt)))


def _timed_line(ax, x, y, t, cmap, linewidth=1.0) -> LineCollection:
    from matplotlib.collections import LineCollection

    points = np.column_stack([x, y])
    segments = np.stack([points[:-1], points[1:]], axis=1)
    lc = LineCollection(segments, cmap=cmap, linewidths=linewidth)
    lc.set_array(t[:-1])
    lc.set_clim(float(t[0]), float(t[-1]))
    ax.add_collection(lc)
    ax.autoscale_view()
    return lc


def _time_colorbar(ax: Axes, lc: LineCollection) -> None:
    ax.figure.colorbar(lc, ax=ax, label="time [s]")


# --- trajectories and phase portraits ---------------------------------------------------
def plot_endpoint_trajectory(
    result: SimulationResult,
    ax: Axes | None = None,
    *,
    cmap: str | None = None,
    colorbar: bool = True,
    target: bool = True,
    shoulder: bool = False,
) -> LineCollection:
    """Endpoint path [m] coloured by time [s] (Figs. 3 and 9), with the target line.

    Parameters
    ----------
    result : SimulationResult
    ax : Axes, optional
        Where to draw (the current axes when omitted).
    cmap : str, optional
        Colour map of time; :func:`time_colormap` by default.
    colorbar : bool
        Draw a time colour bar beside ``ax``.
    target : bool
        Draw the target's segment (dashed, its end points dotted), labelled
        ``"target line"`` for a legend.
    shoulder : bool
        Mark the shoulder joint at the origin.

    Returns
    -------
    LineCollection
        The coloured path (its colour bar, when drawn, is ``lc.colorbar``).
    """
    from matplotlib import patheffects

    ax = _ax(ax)
    k = _every(result)
    p, t = result.endpoint[::k], result.t[::k]
    lc = _timed_line(ax, p[:, 0], p[:, 1], t, cmap or time_colormap(result))
    if target:
        ends = result.task.endpoints
        halo = [patheffects.withStroke(linewidth=3.5, foreground="w")]
        ax.plot(ends[:, 0], ends[:, 1], "k--", linewidth=1.6, label="target line", zorder=3,
                path_effects=halo)  # fmt: skip
        ax.plot(ends[:, 0], ends[:, 1], "ko", markersize=4, markeredgecolor="w", zorder=3)
    if shoulder:
        ax.plot([0.0], [0.0], "ks", markersize=6, label="shoulder (origin)", zorder=3)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    if colorbar:
        _time_colorbar(ax, lc)
    return lc


def plot_phase_portrait(
    result: SimulationResult,
    joint: int,
    ax: Axes | None = None,
    *,
    cmap: str | None = None,
    neutral: bool | float | Sequence[float] | None = True,
    colorbar: bool = False,
) -> LineCollection:
    """Angle [deg] against angular velocity [deg/s] of ``joint``, coloured by time (Fig. 4).

    Parameters
    ----------
    result : SimulationResult
    joint : int
        Joint index (0 = shoulder on the paper's arm).
    ax : Axes, optional
    cmap : str, optional
        Colour map of time; :func:`time_colormap` by default.
    neutral : bool, float or sequence of float
        ``True`` marks the neutral angle of the result's gains (when the
        controller has one) by a dotted vertical line and a star at zero
        velocity; a number or sequence gives the neutral angles [rad];
        ``False`` marks nothing.
    colorbar : bool
        Draw a time colour bar beside ``ax``.

    Returns
    -------
    LineCollection
        The coloured portrait.
    """
    ax = _ax(ax)
    j = _joint(result, joint)
    k = _every(result)
    q = np.degrees(result.q[::k, j])
    qd = np.degrees(result.qd[::k, j])
    lc = _timed_line(ax, q, qd, result.t[::k], cmap or time_colormap(result))
    name = result.arm.joint_names[j]
    ax.set_xlabel(f"{name} angle [deg]")
    ax.set_ylabel(f"{name} velocity [deg/s]")
    qn = _neutral(result, neutral)
    if qn is not None:
        deg = math.degrees(float(qn[j]))
        ax.axvline(deg, color="0.2", linestyle=":", linewidth=1.2, zorder=3)
        ax.plot([deg], [0.0], "k*", markersize=10, markeredgecolor="w", zorder=4,
                label=f"neutral {deg:.0f}°")  # fmt: skip
        lo, hi = ax.get_xlim()
        right = deg > 0.5 * (lo + hi)  # the label on the side with room
        ax.text(deg, 0.98, f"neutral {deg:.0f}° " if right else f" neutral {deg:.0f}°",
                transform=ax.get_xaxis_transform(), va="top", ha="right" if right else "left",
                fontsize=8, color="0.2")  # fmt: skip
    if colorbar:
        _time_colorbar(ax, lc)
    return lc


def plot_joint_pair(
    result: SimulationResult,
    ax: Axes | None = None,
    *,
    joints: tuple[int, int] = (0, 1),
    cmap: str | None = None,
    correlation: float | None = None,
    neutral: bool | float | Sequence[float] | None = True,
    colorbar: bool = False,
) -> LineCollection:
    """Second against first joint angle [deg] coloured by time (Fig. 5: elbow against shoulder).

    Parameters
    ----------
    result : SimulationResult
    ax : Axes, optional
    joints : pair of int
        The joints on the x and y axes.
    cmap : str, optional
        Colour map of time; :func:`time_colormap` by default.
    correlation : float, optional
        Printed on the panel (e.g. the last cycle's from :func:`tacitarm.cycle_metrics`).
    neutral : bool, float or sequence of float
        As in :func:`plot_phase_portrait`: a star at the neutral posture.
    colorbar : bool
        Draw a time colour bar beside ``ax``.

    Returns
    -------
    LineCollection
    """
    ax = _ax(ax)
    a, b = (_joint(result, j) for j in joints)
    k = _every(result)
    lc = _timed_line(ax, np.degrees(result.q[::k, a]), np.degrees(result.q[::k, b]),
                     result.t[::k], cmap or time_colormap(result))  # fmt: skip
    names = result.arm.joint_names
    ax.set_xlabel(f"{names[a]} angle [deg]")
    ax.set_ylabel(f"{names[b]} angle [deg]")
    qn = _neutral(result, neutral)
    if qn is not None:
        na, nb = math.degrees(float(qn[a])), math.degrees(float(qn[b]))
        ax.plot([na], [nb], "k*", markersize=11, markeredgecolor="w", zorder=4,
                label=f"neutral ({na:.0f}°, {nb:.0f}°)")  # fmt: skip
    if correlation is not None:
        ax.text(0.03, 0.97, f"r = {correlation:.2f}", transform=ax.transAxes, va="top",
                bbox={"boxstyle": "round", "facecolor": "w", "alpha": 0.85})  # fmt: skip
    if colorbar:
        _time_colorbar(ax, lc)
    return lc


# --- the integrated torque (Fig. 6) ------------------------------------------------------
def _integral_label(result: SimulationResult, j: int, C: float, centred: bool = False) -> str:
    term = r"$C\int\tau_\mathrm{FB}\,dt$" + (" − cycle mean" if centred else "")
    return f"{term}, {result.arm.joint_names[j]} [N m]\n(C = {C:g} 1/s)"


def plot_feedback_integral(
    result: SimulationResult,
    joint: int = 2,
    ax: Axes | None = None,
    *,
    gain: float | None = None,
    cmap: str | None = None,
    colorbar: bool = False,
) -> LineCollection:
    """``C`` times the integral of the feedback torque of ``joint`` [N m] over time (Fig. 6).

    For tacit learning this is the applied feedforward; for feedback control the
    same term is computed from the recorded feedback torque but was not applied.

    Parameters
    ----------
    result : SimulationResult
    joint : int
        Joint index (2 = the paper's wrist).
    ax : Axes, optional
    gain : float, optional
        The gain C [1/s]; read from ``result.controller["gains"]["C"]`` when omitted.
    cmap : str, optional
    colorbar : bool

    Returns
    -------
    LineCollection

    Raises
    ------
    ParameterError
        When ``gain`` is omitted and the result's controller has no gain C.
    """
    ax = _ax(ax)
    j = _joint(result, joint)
    C = _gain_C(result, j, gain)
    k = _every(result)
    y = C * result.feedback_integral()[::k, j]
    t = result.t[::k]
    lc = _timed_line(ax, t, y, t, cmap or time_colormap(result))
    ax.set_xlabel("time [s]")
    ax.set_ylabel(_integral_label(result, j, C))
    if colorbar:
        _time_colorbar(ax, lc)
    return lc


def plot_feedback_integral_cycles(
    result: SimulationResult,
    joint: int = 2,
    ax: Axes | None = None,
    *,
    gain: float | None = None,
    cmap: str | None = None,
    period: float | None = None,
    centred: bool = False,
    colorbar: bool = False,
) -> LineCollection:
    """The integrated torque term within each cycle, cycles overlaid (Fig. 6).

    Each whole reaching cycle is drawn against the time within the cycle
    [s] and coloured by its time in the run, so that a term that converges
    to a fixed pattern shows as curves that collapse onto one.

    Parameters
    ----------
    result : SimulationResult
    joint : int
        Joint index (2 = the paper's wrist).
    ax : Axes, optional
    gain : float, optional
        The gain C [1/s]; read from ``result.controller["gains"]["C"]`` when omitted.
    cmap : str, optional
    period : float, optional
        Cycle length [s]; the task's period by default.
    centred : bool
        Subtract each cycle's mean, to compare shapes only.
    colorbar : bool

    Returns
    -------
    LineCollection
        One polyline per whole cycle, coloured by the cycle's mid time [s].
    """
    from matplotlib.collections import LineCollection

    ax = _ax(ax)
    j = _joint(result, joint)
    C = _gain_C(result, j, gain)
    T = result.task.period if period is None else v.real("period [s]", period, positive=True)
    per = v.whole_steps(T, result.dt, minimum=2)
    if per is None:
        raise v.ParameterError(
            f"period [s] must be a whole number (>= 2) of steps of dt = {result.dt!r}, got {T!r}"
        )
    K = result.t.shape[0] // per
    if K < 1:
        raise v.ParameterError(
            f"result must span at least one cycle of {T:g} s, it spans "
            f"{result.t.shape[0] * result.dt:g} s"
        )
    y = C * result.feedback_integral()[: K * per, j].reshape(K, per)
    if centred:
        y = y - y.mean(axis=1, keepdims=True)
    k = _every(result, _CYCLE_DRAW_RATE)
    idx = np.r_[np.arange(0, per, k), per - 1]
    phase = idx * result.dt
    lines = [np.column_stack([phase, y[c, idx]]) for c in range(K)]
    lc = LineCollection(lines, cmap=cmap or time_colormap(result), linewidths=1.0)
    lc.set_array((np.arange(K) + 0.5) * T)
    lc.set_clim(0.0, K * T)
    ax.add_collection(lc)
    ax.autoscale_view()
    ax.set_xlim(0.0, T)
    ax.set_xlabel("time within the cycle [s]")
    ax.set_ylabel(_integral_label(result, j, C, centred))
    if colorbar:
        _time_colorbar(ax, lc)
    return lc


# --- per-cycle metrics (Figs. 7 and 8) ------------------------------------------------------
def plot_cycle_metrics(
    metrics: CycleMetrics,
    ax: Sequence[Axes] | None = None,
    *,
    joint_names: Sequence[str] | None = None,
    legend: bool = True,
) -> dict[str, list[Line2D]]:
    """Per-cycle error (top), energy total/FF/FB (middle) and energy per joint (bottom).

    Figs. 7 and 8. The total is drawn dashed and thick on top of FF and FB,
    so it stays visible where it equals one of them (FB for feedback control).

    Parameters
    ----------
    metrics : CycleMetrics
    ax : sequence of 3 Axes, optional
        Error, energy and energy-per-joint axes (a new figure when omitted).
    joint_names : sequence of str, optional
        One per joint, e.g. ``result.arm.joint_names``; ``"joint 1"``, ... when omitted.
    legend : bool
        Draw the legends, outside the axes on the right.

    Returns
    -------
    dict
        ``{"error": [...], "energy": [total, FF, FB], "joints": [...]}`` lists of Line2D.
    """
    top, mid, bottom = _axes_seq(ax, 3, "error, energy, energy per joint")
    n = metrics.energy_joint.shape[1]
    if joint_names is None:
        names = [f"joint {j + 1}" for j in range(n)]
    else:
        names = [str(s) for s in joint_names]
        if len(names) != n:
            raise v.ParameterError(
                f"joint_names must name the {n} joints of the metrics, got {v._fmt(joint_names)}"
            )
    unit = energy_unit(metrics.energy_reading)
    if metrics.energy_reading != "abs_work":  # name a reading other than the default
        unit += f"] ({metrics.energy_reading}"
    t = metrics.t_end
    out = {"error": top.plot(t, metrics.error_rms, "k.-", label="RMS error")}
    top.set_ylabel("RMS error [m]")
    out["energy"] = (
        mid.plot(t, metrics.energy, color="k", linestyle="--", linewidth=2.4, marker="o",
                 markersize=5, markerfacecolor="none", zorder=3, label="total")
        + mid.plot(t, metrics.energy_ff, ".-", color="tab:blue", label="FF")
        + mid.plot(t, metrics.energy_fb, ".-", color="tab:red", label="FB")
    )  # fmt: skip
    mid.set_ylabel(f"energy per cycle [{unit}]")
    out["joints"] = []
    for j in range(n):
        out["joints"] += bottom.plot(t, metrics.energy_joint[:, j], ".-",
                                     color=_JOINT_COLOURS[j % len(_JOINT_COLOURS)],
                                     label=names[j])  # fmt: skip
    bottom.set_ylabel(f"energy per joint [{unit}]")
    bottom.set_xlabel("time [s] (end of cycle)")
    for a in (top, mid, bottom):
        a.grid(True, alpha=0.3)
    if legend:
        for a in (mid, bottom):
            a.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    return out
