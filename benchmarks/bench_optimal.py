"""Speed of the model-based optimal control: one IPOPT solve per load, the second warm-started.

Run with ``python benchmarks/bench_optimal.py``; prints a table of measured figures.
"""

from __future__ import annotations

import time

from tacitarm.optimal.periodic import OptimalControlSettings, solve_periodic
from tacitarm.paper import paper_arm, paper_task


def main() -> None:
    rows = []
    for intervals in (50, 100):
        settings = OptimalControlSettings(n_intervals=intervals)
        t0 = time.perf_counter()
        first = solve_periodic(paper_arm(0.0), paper_task(), settings)
        t_first = time.perf_counter() - t0
        t0 = time.perf_counter()
        warm = solve_periodic(paper_arm(0.5), paper_task(), settings, initial=first)
        t_warm = time.perf_counter() - t0
        t0 = time.perf_counter()
        cold = solve_periodic(paper_arm(0.5), paper_task(), settings)
        t_cold = time.perf_counter() - t0
        rows += [
            (f"{intervals} intervals, 0 kg, cold start", t_first, first.iterations, first.energy),
            (f"{intervals} intervals, 0.5 kg, warm start from 0 kg", t_warm, warm.iterations,
             warm.energy),
            (f"{intervals} intervals, 0.5 kg, cold start", t_cold, cold.iterations, cold.energy),
        ]  # fmt: skip
    width = max(len(r[0]) for r in rows)
    head = f"{'time [s]':>9}  {'iterations':>10}  {'energy [J]':>10}"
    print(f"{'solve (build + IPOPT)':<{width}}  {head}")
    print("-" * (width + 37))
    for name, t, it, e in rows:
        print(f"{name:<{width}}  {t:>9.2f}  {it:>10d}  {e:>10.2f}")


if __name__ == "__main__":
    main()
