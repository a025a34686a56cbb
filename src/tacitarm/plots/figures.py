"""Plot functions for results and metrics. Each takes ``ax=`` and returns what it drew.

Nothing here simulates: the functions read :class:`SimulationResult` and
:class:`CycleMetrics` objects. Colours follow the paper: the ``cool`` colour
map for PD, ``jet`` for tacit learning, both mapping time [s].
"""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection

from tacitarm import _validation as v
from tacitarm.metrics.cycles import CycleMetrics
from tacitarm.simulation.result import SimulationResult

__all__ = [
    "plot_cycle_metrics",
    "plot_endpoint_trajectory",
    "plot_feedback_integral",
    "plot_joint_pair",
    "plot_phase_portrait",
    "time_colormap",
]

#: Samples kept per second of simulated time when drawing long runs.
DRAW_RATE = 50.0


def time_colormap(result: SimulationResult) -> str:
    """The paper's colour map for a run: ``"jet"`` for tacit learning, ``"cool"`` otherwise."""
    return "jet" if result.controller.get("learning") else "cool"


def _ax(ax: Axes | None) -> Axes:
    if ax is None:
        import matplotlib.pyplot as plt

        ax = plt.gca()
    return ax


def _every(result: SimulationResult) -> int:
    return max(1, round(1.0 / (DRAW_RATE * result.dt)))


def _timed_line(ax, x, y, t, cmap, linewidth=1.0) -> LineCollection:
    points = np.column_stack([x, y])
    segments = np.stack([points[:-1], points[1:]], axis=1)
    lc = LineCollection(segments, cmap=cmap, linewidths=linewidth)
    lc.set_array(t[:-1])
    lc.set_clim(float(t[0]), float(t[-1]))
    ax.add_collection(lc)
    ax.autoscale_view()
    return lc


def plot_endpoint_trajectory(
    result: SimulationResult,
    ax: Axes | None = None,
    *,
    cmap: str | None = None,
    colorbar: bool = True,
    target: bool = True,
) -> LineCollection:
    """Endpoint path [m] coloured by time [s] (Fig. 3), with the target line.

    Returns
    -------
    LineCollection
        The coloured path (its colour bar, when drawn, is ``lc.colorbar``).
    """  # fmt: skip
    ax = _ax(ax)
    k = _every(result)
    p, t = result.endpoint[::k], result.t[::k]
    lc = _timed_line(ax, p[:, 0], p[:, 1], t, cmap or time_colormap(result))
    if target:
        ends = result.task.endpoints
        ax.plot(ends[:, 0], ends[:, 1], "k--", linewidth=1.5, label="target line")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    if colorbar:
        ax.figure.colorbar(lc, ax=ax, label="time [s]")
    return lc


def plot_phase_portrait(
    result: SimulationResult, joint: int, ax: Axes | None = None, *, cmap: str | None = None
) -> LineCollection:
    """Angle [deg] against angular velocity [deg/s] of ``joint``, coloured by time (Fig. 4)."""
    ax = _ax(ax)
    n = result.n_joints
    if not 0 <= int(joint) < n:
        raise v.ParameterError(f"joint must be in [0, {n - 1}], got {joint!r}")
    k = _every(result)
    q = np.degrees(result.q[::k, joint])
    qd = np.degrees(result.qd[::k, joint])
    lc = _timed_line(ax, q, qd, result.t[::k], cmap or time_colormap(result))
    name = result.arm.joint_names[joint]
    ax.set_xlabel(f"{name} angle [deg]")
    ax.set_ylabel(f"{name} velocity [deg/s]")
    return lc


def plot_joint_pair(
    result: SimulationResult,
    ax: Axes | None = None,
    *,
    joints: tuple[int, int] = (0, 1),
    cmap: str | None = None,
    correlation: float | None = None,
) -> LineCollection:
    """Elbow against shoulder angle [deg] coloured by time (Fig. 5), with a correlation label.

    ``correlation`` (e.g. the last cycle's from :func:`tacitarm.cycle_metrics`) is
    printed on the panel when given.
    """  # fmt: skip
    ax = _ax(ax)
    k = _every(result)
    a, b = joints
    lc = _timed_line(ax, np.degrees(result.q[::k, a]), np.degrees(result.q[::k, b]),
                     result.t[::k], cmap or time_colormap(result))  # fmt: skip
    names = result.arm.joint_names
    ax.set_xlabel(f"{names[a]} angle [deg]")
    ax.set_ylabel(f"{names[b]} angle [deg]")
    if correlation is not None:
        ax.text(0.03, 0.95, f"r = {correlation:.2f}", transform=ax.transAxes, va="top")
    return lc


def plot_feedback_integral(
    result: SimulationResult,
    joint: int = 2,
    ax: Axes | None = None,
    *,
    gain: float = 0.15,
    cmap: str | None = None,
) -> LineCollection:
    """``gain`` times the integral of the feedback torque of ``joint`` [N m] over time (Fig. 6).

    For tacit learning this is the applied feedforward; for feedback control the
    same term is computed from the recorded feedback torque but was not applied.
    """  # fmt: skip
    ax = _ax(ax)
    k = _every(result)
    y = gain * result.feedback_integral()[::k, joint]
    t = result.t[::k]
    lc = _timed_line(ax, t, y, t, cmap or time_colormap(result))
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"C x integral of {result.arm.joint_names[joint]} feedback torque [N m]")
    return lc


def plot_cycle_metrics(
    metrics: CycleMetrics, axes=None, *, joint_names=("shoulder", "elbow", "wrist")
) -> dict[str, list]:
    """Per-cycle error (top), energy total/FF/FB (middle) and energy per joint (bottom).

    Figs. 7 and 8. ``axes`` is a sequence of three axes (a new figure when omitted).

    Returns
    -------
    dict
        ``{"error": [...], "energy": [...], "joints": [...]}`` lists of Line2D.
    """
    if axes is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(3, 1, sharex=True, figsize=(6, 7))
    top, mid, bottom = axes
    t = metrics.t_end
    out = {"error": top.plot(t, metrics.error_rms, "k.-", label="RMS error")}
    top.set_ylabel("RMS error [m]")
    out["energy"] = (
        mid.plot(t, metrics.energy, "k.-", label="total")
        + mid.plot(t, metrics.energy_ff, "b.-", label="FF")
        + mid.plot(t, metrics.energy_fb, "r.-", label="FB")
    )
    mid.set_ylabel("energy [J]")
    mid.legend(loc="upper right")
    colours = ("r", "g", "b")
    out["joints"] = []
    for j in range(metrics.energy_joint.shape[1]):
        label = joint_names[j] if j < len(joint_names) else f"joint{j + 1}"
        out["joints"] += bottom.plot(t, metrics.energy_joint[:, j], ".-",
                                     color=colours[j % 3], label=label)  # fmt: skip
    bottom.set_ylabel("energy per joint [J]")
    bottom.set_xlabel("time [s] (end of cycle)")
    bottom.legend(loc="upper right")
    return out
