"""Speed of feedback-error learning on the compiled path against a tacit-learning run.

Run with ``python benchmarks/bench_fel.py [--repeats 15]``. Prints a table: wall time
of the paper's 70 s run at 1 ms (0.5 kg, native engine, compiled loop, full
recording; median of repeats after compilation) for tacit learning (eq. 2) and
for FEL (a) with its default 8 harmonics (and with 16), the ratio to tacit,
and the one-off costs outside the loop (the inverse-kinematics plan). The
goal: FEL at no more than three times the cost of a tacit run.
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

from tacitarm import TacitarmWarning, simulate
from tacitarm.controllers.fel import FELController, FELGains
from tacitarm.experiments.contrasts import ik_desired
from tacitarm.paper import START_POSTURE, make_controller, paper_arm, paper_task

DURATION = 70.0


def median_time(make, arm, task, repeats: int) -> float:
    """Median wall time [s] of ``repeats`` 70 s runs, after one run that compiles the loop."""
    simulate(arm, make(), task, START_POSTURE, duration=DURATION, compiled=True)
    times = []
    for _ in range(repeats):
        c = make()
        t0 = time.perf_counter()
        simulate(arm, c, task, START_POSTURE, duration=DURATION, compiled=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args()
    warnings.simplefilter("ignore", TacitarmWarning)
    arm, task = paper_arm(0.5), paper_task()
    t0 = time.perf_counter()
    plan = ik_desired(arm, task)
    t_ik = time.perf_counter() - t0
    steps = round(DURATION / 1e-3)
    tacit = median_time(lambda: make_controller("tacit"), arm, task, args.repeats)
    rows = [("tacit learning (eq. 2)", tacit)]
    for H in (8, 16):
        label = f"FEL (a), {H} harmonics ({2 * H + 1} basis functions)"
        t = median_time(
            lambda H=H: FELController(plan, FELGains(n_harmonics=H)), arm, task, args.repeats
        )
        rows.append((label, t))
    base = rows[0][1]
    print(
        f"70 s runs at dt 1 ms ({steps} steps), 0.5 kg, native engine, compiled loop, full "
        f"recording; median of {args.repeats}"
    )
    print(f"{'controller':46} {'wall [ms]':>10} {'Msteps/s':>9} {'x tacit':>8}")
    for label, t in rows:
        print(f"{label:46} {1e3 * t:10.2f} {steps / t / 1e6:9.2f} {t / base:8.2f}")
    ratio = rows[1][1] / base
    verdict = "met" if ratio <= 3.0 else "MISSED"
    print(f"FEL (a), default gains, at {ratio:.2f} x tacit: goal <= 3 x {verdict}")
    print(f"one-off: inverse-kinematics plan ({plan.nodes} rows) {1e3 * t_ik:.0f} ms")


if __name__ == "__main__":
    main()
