"""Benchmark of the batch engine: many runs at once, per-cycle metrics in the loop.

    python benchmarks/bench_batch.py [--runs 1000] [--threads 2]

Prints a table of measured figures: 1000 runs of the paper's 70 s tacit task
at 1 ms, 0.5 kg, each with its own gains (k and C drawn from the paper's
neighbourhood with a seed), ``record="cycles"``; wall time, time per
arm-step and the peak memory of the batch beyond the interpreter; and the
cost per step for other numbers of joints.
"""

from __future__ import annotations

import argparse
import resource
import time
import tracemalloc

import numpy as np

from tacitarm import Run, TacitLearningController, TaskSpaceGains, simulate, simulate_batch
from tacitarm.paper import START_POSTURE, paper_arm, paper_task


def runs(count: int, duration: float = 70.0, seed: int = 0) -> list[Run]:
    rng = np.random.default_rng(seed)
    arm, task = paper_arm(0.5), paper_task()
    out = []
    for k, C in zip(rng.uniform(15.0, 25.0, count), rng.uniform(0.1, 0.2, count), strict=True):
        g = TaskSpaceGains(START_POSTURE, float(k), (0.0, 0.0, 0.05), 0.01, float(C))
        out.append(Run(arm, TacitLearningController(g), task, START_POSTURE, duration))
    return out


def per_step_ns(n: int, repeats: int = 7) -> float:
    from tacitarm import ArmParams, FeedbackController, Segment

    w = np.linspace(1.5, 0.5, n)
    L = 0.637 * w / w.sum()
    m = 1.08 * w / w.sum()
    arm = ArmParams(
        tuple(
            Segment(float(a), float(b), 0.45 * float(a), float(b) * (0.3 * a) ** 2)
            for a, b in zip(L, m, strict=True)
        ),
        load_mass=0.1,
    )
    neutral = (0.0, np.pi / 2) + (0.0,) * (n - 2)
    g = TaskSpaceGains(neutral, 20.0, (0.0,) * (n - 1) + (0.05,), 0.01, 0.15)
    ctrl = FeedbackController(g)
    kw = {"record": "every:1000"}
    simulate(arm, ctrl, paper_task(), neutral, duration=1.0, **kw)

    def best(duration: float) -> float:
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            simulate(arm, ctrl, paper_task(), neutral, duration=duration, **kw)
            ts.append(time.perf_counter() - t0)
        return min(ts)

    # the difference of a 40 s and a 10 s run: the loop's cost per step, without the
    # fixed cost of a call (validation, the step check, the result)
    return (best(40.0) - best(10.0)) / 30000 * 1e9


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    simulate_batch(runs(4, 4.0), record="cycles", threads=args.threads)  # compile / load
    walls = []
    for _ in range(3):  # timed without tracemalloc, which slows every allocation
        batch = runs(args.runs)
        t0 = time.perf_counter()
        out = simulate_batch(batch, record="cycles", threads=args.threads)
        walls.append(time.perf_counter() - t0)
    wall = min(walls)
    batch = runs(args.runs)
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    tracemalloc.start()
    out = simulate_batch(batch, record="cycles", threads=args.threads)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t1 = time.perf_counter()
    df = out.cycles()
    t_df = time.perf_counter() - t1
    steps = args.runs * 70000
    ok = sum(s["status"] == "ok" for s in out.status)
    rows = [
        (
            f"{args.runs} runs x 70 s tacit, record='cycles', {args.threads} threads",
            f"{wall:.2f} s",
        ),
        ("per arm-step (wall / runs / steps)", f"{wall / steps * 1e9:.1f} ns"),
        ("peak memory of the batch (tracemalloc, numpy buffers)", f"{peak / 2**20:.1f} MB"),
        ("growth of the process's peak RSS during the batch", f"{(rss1 - rss0) / 1024:.1f} MB"),
        ("runs that ended ok", f"{ok} of {args.runs}"),
        (f"cycles() DataFrame ({len(df)} rows)", f"{t_df:.2f} s"),
    ]
    for n in (2, 3, 4, 6, 8):
        rows.append(
            (
                f"loop cost per step, n = {n} (PD, every 1000th step recorded)",
                f"{per_step_ns(n):.0f} ns",
            )
        )
    width = max(len(r[0]) for r in rows)
    print(f"{'measure':<{width}}  value")
    for name, value in rows:
        print(f"{name:<{width}}  {value}")


if __name__ == "__main__":
    main()
