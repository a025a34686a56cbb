"""``tacitarm animate``: the arm moving, as a GIF (or an MP4 where ffmpeg exists)."""

from __future__ import annotations

import argparse
import math
import shutil
from pathlib import Path
from typing import Any

from tacitarm._progress import Progress
from tacitarm._validation import ParameterError
from tacitarm.cli._parser import check_out_file
from tacitarm.cli._worker import call_interruptibly
from tacitarm.paper import scenario
from tacitarm.result import SimulationResult

try:  # the plots extra: matplotlib
    from tacitarm.plots import animation
except ImportError as exc:  # pragma: no cover - installed in the test setup
    animation = None  # type: ignore[assignment]
    PLOTS_MISSING: str | None = str(exc)
else:
    PLOTS_MISSING = None


def add_parser(sub: Any) -> None:
    """``animate --result FILE.npz | --scenario NAME`` and its options."""
    anim = sub.add_parser("animate", help="animate the arm (GIF, or MP4 where ffmpeg exists)")
    src = anim.add_mutually_exclusive_group(required=True)
    src.add_argument("--result", metavar="FILE.npz", help="a saved result (from run --save)")
    src.add_argument("--scenario", help="a named scenario to simulate first (paper settings)")
    anim.add_argument("--out", default="arm.gif", help="output file, .gif or .mp4")
    anim.add_argument("--start", type=float, default=0.0, help="start time [s] (default: 0)")
    anim.add_argument(
        "--stop",
        type=float,
        default=None,
        help="stop time [s] (default: start + 10 or the end of the run)",
    )
    anim.add_argument("--fps", type=int, default=20, help="frames per second (default: 20)")
    anim.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="simulated seconds per second of animation (default: 1)",
    )


def _check_frames(args: argparse.Namespace, start: float, stop: float) -> None:
    n = animation.frame_count(start, stop, args.fps, args.speed)
    if n > animation.MAX_FRAMES:
        raise ParameterError(
            f"the animation would have {n} frames ((--stop {stop:g} - --start {start:g}) s "
            f"x --fps {args.fps} / --speed {args.speed:g}), more than the cap of "
            f"{animation.MAX_FRAMES}; raise --speed, lower --fps or narrow --start/--stop"
        )


def command(args: argparse.Namespace) -> int:
    """Run ``animate``."""
    if animation is None:
        raise ParameterError(
            f"animate needs matplotlib ({PLOTS_MISSING}); install it with pip install "
            "'tacitarm[plots]'"
        )
    out = check_out_file(args.out, "--out")
    suffix = out.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ParameterError(
            f"--out {args.out!r}: the suffix must be .gif or .mp4, got {suffix!r}"
        )
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise ParameterError(
            f"--out {args.out!r}: an .mp4 needs ffmpeg, which is not installed here (not on "
            "PATH); install it or write a .gif"
        )
    if args.fps < 1:
        raise ParameterError(f"--fps must be >= 1, got {args.fps}")
    if not math.isfinite(args.speed) or args.speed <= 0.0:
        raise ParameterError(f"--speed must be > 0 and finite, got {args.speed!r}")
    if args.stop is not None and math.isfinite(args.stop) and args.stop > args.start:
        _check_frames(args, args.start, args.stop)  # before any simulation
    with Progress() as progress:
        if args.result:
            res = SimulationResult.load(args.result)
        else:
            progress(f"simulating {args.scenario}")
            res = call_interruptibly(scenario(args.scenario).run)
        t_end = len(res.t) * res.dt
        stop = min(args.start + 10.0, t_end) if args.stop is None else args.stop
        if math.isfinite(stop) and stop > args.start:
            _check_frames(args, args.start, stop)
        if out.parent != Path(""):
            out.parent.mkdir(parents=True, exist_ok=True)
        progress(f"writing {out}")
        path = animation.animate_arm(
            res,
            out,
            start=args.start,
            stop=args.stop,
            fps=args.fps,
            speed=args.speed,
            progress=progress.frames,
        )
    print(f"animation written to {path}")
    return 0
