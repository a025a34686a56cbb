"""Cost of sensory delay and motor noise on the compiled path against a plain tacit run.

    python benchmarks/bench_perturbations.py [--repeats 15]

Prints a table: the paper's 70 s tacit run at 1 ms, 0.5 kg, full record,
median wall time via ``simulate``, plain and with a 5 ms delay buffer, 5 %
signal-dependent motor noise, both, and a curl field; and each one's ratio to
the plain run (the goal: at most 3).
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings

from tacitarm import VelocityField, simulate
from tacitarm.paper import START_POSTURE, make_controller, paper_arm, paper_task

CASES = {
    "plain tacit": {},
    "delay 5 ms": {"delay": 0.005},
    "motor noise 5 %": {"motor_noise": 0.05, "seed": 1},
    "delay 5 ms and noise 5 %": {"delay": 0.005, "motor_noise": 0.05, "seed": 1},
    "curl field 2 N s/m": {"field": VelocityField.curl(2.0)},
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args()
    arm, task = paper_arm(0.5), paper_task()
    times = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # some cases do not settle: timing only
        for name, kw in CASES.items():

            def once(kw=kw):
                t0 = time.perf_counter()
                res = simulate(
                    arm, make_controller("tacit"), task, START_POSTURE, duration=70.0, **kw
                )
                assert res.t.shape[0] == 70_000  # every case runs all its steps
                return time.perf_counter() - t0

            once()
            times[name] = statistics.median(once() for _ in range(args.repeats))
    base = times["plain tacit"]
    width = max(map(len, times))
    print(f"{'70 s run, 0.5 kg, compiled':<{width}}  {'median [ms]':>11}  {'x plain':>7}")
    for name, t in times.items():
        print(f"{name:<{width}}  {1e3 * t:>11.2f}  {t / base:>7.2f}")


if __name__ == "__main__":
    main()
