"""Benchmark of the sensitivity analysis of Table 1 (:mod:`tacitarm.experiments.sensitivity`).

    python benchmarks/bench_sensitivity.py [--threads 2] [--quick]

Measures, after a warm-up that compiles the kernels:

- one setting (Table 1's six runs of 70 s) on its own, and per setting
  inside a chunk of 128 settings (768 runs in one ``simulate_batch``), the
  way the analysis runs them;
- the default analyses end to end: Sobol with 256 base samples (2,304
  settings) and Morris with 64 trajectories (512 settings), with the share
  of the time outside the simulations (building the runs, reading the
  cycles, SALib's sampling and indices).

``--quick`` times Sobol with 32 base samples and Morris with 8 trajectories
instead of the defaults.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tacitarm.experiments import sensitivity as sens


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=None, help="numba threads (default: all)")
    ap.add_argument("--quick", action="store_true", help="small analyses instead of defaults")
    args = ap.parse_args()
    space = sens.parameter_space()
    rng = np.random.default_rng(0)
    lo = np.array([p.low for p in space])
    hi = np.array([p.high for p in space])

    sens.evaluate(lo[None, :], duration=4.0, times=(4.0,), threads=args.threads)  # compile
    rows = []
    _, t1 = _timed(lambda: sens.evaluate(lo[None, :], threads=args.threads))
    rows.append(("one setting alone (6 runs of 70 s)", 1, t1, t1))
    X = lo + (hi - lo) * rng.random((128, len(space)))
    _, tc = _timed(lambda: sens.evaluate(X, threads=args.threads))
    rows.append(("a chunk of 128 settings (768 runs)", 128, tc, tc / 128))

    default = sens.DEFAULT_SAMPLES
    plans = (
        (("sobol", 32), ("morris", 8))
        if args.quick
        else (("sobol", default["sobol"]), ("morris", default["morris"]))
    )
    per_setting = tc / 128
    for method, n in plans:
        res, t = _timed(lambda m=method, n=n: sens.sensitivity(n, m, threads=args.threads))
        k = res.X.shape[0] + 1
        rows.append((f"{method}, {n} {'base samples' if method == 'sobol' else 'trajectories'}",
                     k, t, t / k))  # fmt: skip
        rows.append(("  of which outside the runs (est.)", k, max(t - k * per_setting, 0.0),
                     max(t / k - per_setting, 0.0)))  # fmt: skip

    threads = args.threads or "all"
    print(f"Sensitivity analysis of Table 1 (threads: {threads})")
    print(f"{'what':<40}{'settings':>10}{'total [s]':>12}{'per setting [ms]':>18}")
    for what, k, t, per in rows:
        print(f"{what:<40}{k:>10}{t:>12.2f}{1e3 * per:>18.1f}")


if __name__ == "__main__":
    main()
