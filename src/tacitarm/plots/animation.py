"""Animate the arm: segments, joints, target and a fading trail, to GIF or MP4."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from tacitarm import _validation as v
from tacitarm.arm.kinematics import joint_positions
from tacitarm.simulation.result import SimulationResult

__all__ = ["animate_arm"]


def animate_arm(
    result: SimulationResult,
    path: str | Path,
    *,
    start: float = 0.0,
    stop: float | None = None,
    fps: int = 20,
    speed: float = 1.0,
    trail: float = 1.0,
    dpi: int = 80,
) -> Path:
    """Write an animation of ``result`` to ``path`` (``.gif``, or ``.mp4`` where ffmpeg exists).

    Parameters
    ----------
    result : SimulationResult
    path : str or Path
        Output file; the suffix picks the format.
    start, stop : float
        Time window [s]; ``stop`` defaults to ``start + 10`` s or the end of the run.
    fps : int
        Frames per second of the animation.
    speed : float
        Simulated seconds per second of animation.
    trail : float
        Length of the fading endpoint trail [s].
    dpi : int
        Resolution of the frames.

    Returns
    -------
    Path
    """
    from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter
    from matplotlib.figure import Figure

    path = Path(path)
    suffix = v.choice("path suffix", path.suffix.lower(), (".gif", ".mp4"))
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise v.ParameterError("path suffix '.mp4' needs ffmpeg, which is not installed; use .gif")
    fps = v.integer("fps", fps, minimum=1)
    speed = v.real("speed", speed, positive=True)
    trail = v.real("trail [s]", trail, nonnegative=True)
    t_end = len(result.t) * result.dt  # the run's duration
    start = v.real("start [s]", start, nonnegative=True)
    stop = min(start + 10.0, t_end) if stop is None else v.real("stop [s]", stop)
    if not start < stop <= t_end + 1e-12:
        raise v.ParameterError(
            f"start and stop [s] must satisfy 0 <= start < stop <= {t_end:g}, got {start}, {stop}"
        )
    times = np.arange(start, stop, speed / fps)
    idx = np.minimum(np.round(times / result.dt).astype(int), len(result.t) - 1)
    trail_n = max(1, round(trail / result.dt))
    P = joint_positions(result.arm.lengths, result.q[idx])

    fig = Figure(figsize=(4, 4), dpi=dpi, layout="constrained")
    ax = fig.add_subplot()
    reach = result.arm.reach * 1.05
    ax.set_xlim(-0.3 * reach, reach)
    ax.set_ylim(-reach, 0.3 * reach)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ends = result.task.endpoints
    ax.plot(ends[:, 0], ends[:, 1], "k:", linewidth=1)
    (arm_line,) = ax.plot([], [], "o-", color="0.2", linewidth=3, markersize=6)
    (target_dot,) = ax.plot([], [], "r*", markersize=10)
    trail_plot = ax.scatter([], [], s=4, c=[], cmap="Blues", vmin=0.0, vmax=1.0)
    label = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top")

    def draw(frame: int):
        j = idx[frame]
        arm_line.set_data(P[frame, :, 0], P[frame, :, 1])
        target_dot.set_data([result.target[j, 0]], [result.target[j, 1]])
        lo = max(0, j - trail_n)
        tr = result.endpoint[lo : j + 1 : 10]
        trail_plot.set_offsets(tr if len(tr) else np.empty((0, 2)))
        trail_plot.set_array(np.linspace(0.2, 1.0, len(tr)))
        label.set_text(f"t = {result.t[j]:.2f} s")
        return arm_line, target_dot, trail_plot, label

    anim = FuncAnimation(fig, draw, frames=len(idx), blit=False)
    writer = PillowWriter(fps=fps) if suffix == ".gif" else FFMpegWriter(fps=fps)
    anim.save(str(path), writer=writer, dpi=dpi)
    return path
