"""Animate the arm: segments, joints, target and a fading trail, to GIF or MP4."""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np

from tacitarm import _validation as v
from tacitarm._io import atomic_path
from tacitarm.arm.kinematics import joint_positions
from tacitarm.result import SimulationResult

__all__ = ["MAX_FRAMES", "animate_arm", "frame_count"]

#: Most frames one animation may have (a frame is held in memory while it is encoded).
MAX_FRAMES = 2000


def frame_count(start: float, stop: float, fps: int, speed: float) -> int:
    """Number of frames of an animation from ``start`` to ``stop`` [s].

    ``ceil((stop - start) * fps / speed)``: one frame every ``speed / fps``
    simulated seconds.
    """
    return max(1, math.ceil((stop - start) * fps / speed - 1e-9))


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
    max_frames: int = MAX_FRAMES,
    progress: Callable[[int, int], None] | None = None,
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
    max_frames : int
        Largest number of frames allowed (default :data:`MAX_FRAMES`); a longer
        animation is refused before any frame is drawn.
    progress : callable, optional
        Called as ``progress(frame, total)`` after each frame is written.

    Returns
    -------
    Path

    Raises
    ------
    ParameterError
        For a bad window, fps, speed or suffix, or more frames than ``max_frames``.

    Notes
    -----
    The file is written under a temporary name in the same folder and renamed
    when complete, so an interrupted write leaves no partial file under ``path``.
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
    max_frames = v.integer("max_frames", max_frames, minimum=1)
    n_frames = frame_count(start, stop, fps, speed)
    if n_frames > max_frames:
        raise v.ParameterError(
            f"the animation would have {n_frames} frames ((stop - start) * fps / speed = "
            f"({stop:g} - {start:g}) s * {fps} / {speed:g}), more than the cap of {max_frames}; "
            "raise speed, lower fps or shorten the window from start to stop"
        )
    times = start + np.arange(n_frames) * (speed / fps)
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

    anim = FuncAnimation(fig, draw, frames=len(idx), blit=False, cache_frame_data=False)
    writer = PillowWriter(fps=fps) if suffix == ".gif" else FFMpegWriter(fps=fps)

    def step(frame: int, total: int) -> None:
        if progress is not None:
            progress(frame + 1, total)

    with atomic_path(path) as tmp:
        anim.save(str(tmp), writer=writer, dpi=dpi, progress_callback=step)
    return path
