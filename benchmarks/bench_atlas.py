"""Benchmark of the atlas's whole gain grid: >= 2,000 runs of 70 s, with and without the store.

    python benchmarks/bench_atlas.py [--threads 2] [--twins]

Prints a table of measured figures: the gain atlas's grid (26 k by 26 C by 3
loads = 2,028 runs of the paper's 70 s line, tacit learning) through
:func:`tacitarm.simulate_batch` (``record="cycles"``) alone, then the same
grid through the resumable store (:func:`tacitarm.sweeps.runner.run_sweep`,
classification included); with ``--twins`` also the atlas's sweep with the
twin of every run (4,056 runs). The goal: the grid within 60 s.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

from tacitarm import simulate_batch
from tacitarm.experiments.atlas import AtlasExperiment, build_atlas_run, gain_experiment


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--twins", action="store_true", help="also time the sweep with twins")
    args = ap.parse_args()
    full = gain_experiment()
    grid = {k: vals for k, vals in full.grid.items() if k != "twin"}
    exp = AtlasExperiment("gain-grid-bench", grid, {**full.base, "twin": 0}, full.duration_s)
    specs = exp.specs()
    n = len(specs)
    steps = n * round(exp.duration_s / 1e-3)
    simulate_batch([build_atlas_run({**specs[0], "duration_s": 2.0})], threads=args.threads)
    t0 = time.perf_counter()
    runs = [build_atlas_run(s) for s in specs]
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    out = simulate_batch(runs, record="cycles", threads=args.threads)
    t_sim = time.perf_counter() - t0
    t0 = time.perf_counter()
    df = out.cycles()
    t_df = time.perf_counter() - t0
    ok = sum(s["status"] == "ok" for s in out.status)
    from tacitarm.sweeps.runner import run_sweep

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        summary = run_sweep(exp, os.path.join(tmp, "gain"), threads=args.threads, progress=False)
        t_store = time.perf_counter() - t0
        twin_row = None
        if args.twins:
            t0 = time.perf_counter()
            run_sweep(full, os.path.join(tmp, "twins"), threads=args.threads, progress=False)
            twin_row = time.perf_counter() - t0
    rows = [
        (f"gain grid: {n} runs x {exp.duration_s:g} s, {args.threads} threads", ""),
        ("build the runs", f"{t_build:.2f} s"),
        ("simulate_batch, record='cycles'", f"{t_sim:.2f} s"),
        ("per arm-step (simulate_batch wall / steps)", f"{t_sim / steps * 1e9:.1f} ns"),
        (f"cycles() DataFrame ({len(df)} rows)", f"{t_df:.2f} s"),
        ("runs that ended ok", f"{ok} of {n}"),
        ("the grid through run_sweep (store + classify)", f"{t_store:.2f} s"),
        (
            "store overhead per run (run_sweep - simulate) / runs",
            f"{(t_store - summary.sim_s) / n * 1e3:.2f} ms",
        ),
        ("goal: the grid within 60 s", "met" if t_store <= 60.0 else "NOT met"),
        ("classes", ", ".join(f"{k} {v}" for k, v in sorted(summary.classes.items()))),
    ]
    if twin_row is not None:
        rows.append(
            (f"atlas sweep with twins ({2 * n} runs) through run_sweep", f"{twin_row:.2f} s")
        )
    width = max(len(r[0]) for r in rows)
    print(f"{'measure':<{width}}  value")
    for name, value in rows:
        print(f"{name:<{width}}  {value}")


if __name__ == "__main__":
    main()
