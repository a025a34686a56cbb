"""Speed of Table 2: the whole ``tacitarm reproduce table2``, one solve, one replay, old and new.

Run with ``python benchmarks/bench_table2.py [--repeats 3] [--no-old]``; prints a table of
measured figures (medians of the repeats, wall time). The replays of the optimal torques
run on the compiled loop (``FeedforwardReplayController.kernel``); ``compiled=False``
reaches the plain-Python loop they ran on before ("old"). Rows:

* ``reproduce table2`` from the command line, in a fresh process (imports, both solves,
  four replays, two tacit runs, the files written), compiled loops already cached (warm);
* ``table2()`` in this process, with the replays compiled (new) and in plain Python (old);
* one solve: 0 kg from the inverse-kinematics guess, 0.5 kg warm-started from it (build
  and IPOPT; IPOPT's own time in its column);
* one replay: the 0.5 kg optimum, 10 cycles about its orbit, compiled and in plain Python.

The goal of issue 22: ``reproduce table2`` within 4 s warm.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
import warnings

from tacitarm import TacitarmWarning
from tacitarm.experiments.table2 import evaluate_solution, table2
from tacitarm.optimal.periodic import solve_periodic
from tacitarm.paper import paper_arm, paper_task

GOAL_S = 4.0


def median_wall(fn, repeats: int) -> tuple[float, object]:
    """Median wall time [s] of ``repeats`` calls of ``fn``, and the last call's value."""
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def cli_table2() -> None:
    with tempfile.TemporaryDirectory() as out:
        subprocess.run(
            [sys.executable, "-m", "tacitarm.cli", "reproduce", "table2", "--format", "json",
             "--out", out],
            check=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-old", action="store_true", help="leave out the plain-Python rows")
    args = ap.parse_args()
    warnings.simplefilter("ignore", TacitarmWarning)
    r = args.repeats
    rows: list[tuple[str, float, str]] = []

    cli_table2()  # compiles (or loads) the loops once: the rows below are warm
    t, _ = median_wall(cli_table2, r)
    rows.append(("reproduce table2 (command line, fresh process)", t, ""))
    t_new, tab = median_wall(table2, r)
    rows.append(("table2(), replays compiled (new)", t_new, ""))
    if not args.no_old:
        t_old, _ = median_wall(lambda: table2(compiled=False), 1)
        rows.append(("table2(), replays in plain Python (old; 1 run)", t_old,
                     f"{t_old / t_new:.1f} x new"))  # fmt: skip
    solves = [row["solve_time_s"] for row in tab.rows]
    rows.append(("  of which IPOPT, 0 kg + 0.5 kg (last run)", sum(solves), ""))

    t0, first = median_wall(lambda: solve_periodic(paper_arm(0.0), paper_task()), r)
    rows.append(("one solve: 0 kg, cold start (build + IPOPT)", t0,
                 f"IPOPT {first.solve_time:.2f} s, {first.iterations} it"))  # fmt: skip
    t5, warm = median_wall(lambda: solve_periodic(paper_arm(0.5), paper_task(), initial=first), r)
    rows.append(("one solve: 0.5 kg, warm from 0 kg (build + IPOPT)", t5,
                 f"IPOPT {warm.solve_time:.2f} s, {warm.iterations} it"))  # fmt: skip

    evaluate_solution(warm, cycles=10)  # loads the loop
    t_fast, _ = median_wall(lambda: evaluate_solution(warm, cycles=10), r)
    rows.append(("one replay: 0.5 kg, 10 cycles about the orbit, compiled", t_fast, ""))
    if not args.no_old:
        t_slow, _ = median_wall(lambda: evaluate_solution(warm, cycles=10, compiled=False), 1)
        rows.append(("one replay: the same in plain Python (old; 1 run)", t_slow,
                     f"{t_slow / t_fast:.0f} x compiled"))  # fmt: skip

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"Table 2 (50 intervals, abs_work, hard tracking; 10 cycles a replay), "
        f"{os.cpu_count()} CPUs, load average {load:.2f} at the end; median of {r} "
        "unless said"
    )
    width = max(len(name) for name, _, _ in rows)
    print(f"{'what':<{width}}  {'wall [s]':>9}  note")
    print("-" * (width + 30))
    for name, t, note in rows:
        print(f"{name:<{width}}  {t:>9.3f}  {note}")
    verdict = "met" if rows[0][1] <= GOAL_S else "MISSED"
    print(f"goal: reproduce table2 <= {GOAL_S:g} s warm: {verdict} ({rows[0][1]:.2f} s)")


if __name__ == "__main__":
    main()
