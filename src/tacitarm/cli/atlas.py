"""``tacitarm atlas``: the stability atlas of tacit learning (sweeps, heat maps, report)."""

from __future__ import annotations

import argparse
import contextlib
import os
from typing import Any

import numba

from tacitarm._validation import ParameterError
from tacitarm.cli._parser import add_out, add_threads, check_out_folder, positive_option

try:  # the sweeps and plots extras (pyarrow, matplotlib)
    from tacitarm.reporting import atlas as atlas_report
except ImportError as exc:  # pragma: no cover - installed in the test setup
    atlas_report = None  # type: ignore[assignment]
    ATLAS_MISSING: str | None = str(exc)
else:
    ATLAS_MISSING = None


def add_parser(sub: Any) -> None:
    """``atlas`` and its options."""
    atlas = sub.add_parser(
        "atlas",
        help="the stability atlas of tacit learning: gain and load-by-direction sweeps, "
        "heat maps, report",
    )
    add_out(atlas, "the atlas's sweeps, heat maps and report")
    atlas.add_argument(
        "--quick", action="store_true", help="a coarse, short atlas (minutes, for a first look)"
    )
    add_threads(atlas)


def print_result(result: Any) -> None:
    """Print what a library command returned: text, a summary, a mapping or paths."""
    if result is None:
        return
    text = getattr(result, "to_text", None)
    if callable(text):
        print(text())
    elif hasattr(result, "report") and hasattr(result, "findings"):  # the atlas's summary
        for line in result.findings:
            print(line)
        print(f"report written to {result.report}")
    elif isinstance(result, dict):
        for key, value in result.items():
            print(f"{key}: {value}")
    elif isinstance(result, (list, tuple)):
        for item in result:
            print(item)
    else:
        print(result)


def command(args: argparse.Namespace) -> int:
    """Run ``atlas``."""
    out = check_out_folder(args.out)
    if atlas_report is None:
        raise ParameterError(
            f"the atlas is not available ({ATLAS_MISSING}); it needs pip install "
            "'tacitarm[sweeps,plots]'"
        )
    positive_option("--threads", args.threads)
    cores = numba.config.NUMBA_NUM_THREADS
    if args.threads is not None and args.threads > cores:
        raise ParameterError(
            f"--threads must be at most {cores} on this machine (its cores), got {args.threads}"
        )
    made = not os.path.lexists(out)
    try:
        # progress as the sweeps show it: a tqdm bar on a terminal, else plain periodic lines
        result = atlas_report.run_atlas(out, quick=args.quick, threads=args.threads, progress=None)
    except BaseException:
        if made:  # a refusal (or an interrupt) before anything was written leaves no folder
            with contextlib.suppress(OSError):
                out.rmdir()  # only if empty
        raise
    print_result(result)
    return 0
