"""Benchmark of sweeps: the store's and the scheduler's overhead against the simulation.

    python benchmarks/bench_sweep.py [--k 16] [--c 16] [--duration 70] [--chunk N]

A gain sweep (k from 5 to 80 N/m by C from 0.02 to 0.6 1/s, the paper's
tacit controller at 0.5 kg, ``--duration`` s runs at 1 ms) is run:

- as one :func:`tacitarm.simulate_batch` (the simulation alone, 2 threads);
- with :func:`tacitarm.sweeps.run_sweep` locally, 2 threads and 1 thread
  (default chunks: 128 runs here, 64 on Dask);
- on a Dask ``LocalCluster`` of 1 worker process (2 threads, then 1) and of
  2 worker processes (1 thread each).

Prints per run: the simulation time (inside ``simulate_batch``), the
store's overhead (building the runs, the cycle tables, the classes and the
Parquet writes) and, on Dask, the scheduler's (the wall time beyond the
setup, the workers' chunk time and the client's writes), each also as a
fraction of the simulation time; and the setup (cluster start, version
check, warm-up), which is paid once per sweep.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

from tacitarm import simulate_batch
from tacitarm.spec import build_run, load_experiment
from tacitarm.sweeps import load, run_sweep


def experiment(nk: int, nc: int, duration: float):
    text = f"""
    name = "bench-gains"
    [run]
    controller = "tacit"
    load_kg = 0.5
    duration_s = {duration!r}
    [sweep]
    "gains.k" = {{ linspace = [5.0, 80.0, {nk}] }}
    "gains.C" = {{ linspace = [0.02, 0.6, {nc}] }}
    """
    return load_experiment("\n".join(line.strip() for line in text.splitlines()))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--k", type=int, default=16, help="k values (default 16)")
    ap.add_argument("--c", type=int, default=16, help="C values (default 16)")
    ap.add_argument("--duration", type=float, default=70.0, help="run length [s] (default 70)")
    ap.add_argument(
        "--chunk", type=int, default=None, help="runs per chunk (default: the sweep's default)"
    )
    args = ap.parse_args()
    exp = experiment(args.k, args.c, args.duration)
    tiny = experiment(1, 2, 2.0)  # two runs: the loop of a batch (lanes), as in the chunks
    n = len(exp)
    work = Path(tempfile.mkdtemp(prefix="bench-sweep-"))
    try:
        for threads in (2, 1):  # compile the parallel loop and the one-thread loop
            simulate_batch([build_run(s) for s in tiny.specs()], record="cycles", threads=threads)
        run_sweep(tiny, work / "warm-up", progress=False)  # first imports (pyarrow), once
        runs = [build_run(s) for s in exp.specs()]
        t0 = time.perf_counter()
        simulate_batch(runs, record="cycles", threads=2)
        sim = time.perf_counter() - t0
        rows = []

        def sweep(label, parallel=1, **kw):
            out = work / label.replace(" ", "_").replace(",", "")
            s = run_sweep(exp, out, chunk_size=args.chunk, progress=False, **kw)
            assert s.runs_done == n and s.complete
            rows.append((label, parallel, s, out))

        sweep("local, 2 threads", threads=2)
        sweep("local, 1 thread", threads=1)
        sweep("LocalCluster 1 worker x 2 threads", workers=1, threads=2)
        sweep("LocalCluster 1 worker x 1 thread", workers=1, threads=1)
        sweep("LocalCluster 2 workers x 1 thread", parallel=2, workers=2, threads=1)

        ref = load(rows[0][3])
        same = all(
            load(r[3]).runs.equals(ref.runs) and load(r[3]).cycles.equals(ref.cycles)
            for r in rows[1:]
        )
        print(
            f"sweep of {n} runs of {args.duration:g} s at 1 ms (tacit, 0.5 kg, k x C grid), "
            f"{'chunks as given' if args.chunk else 'default chunks'} (runs per chunk in "
            f"the 'chunk' column), {os.cpu_count()} CPUs"
        )
        print(f"simulate_batch alone, 2 threads: {sim:.2f} s, {1e3 * sim / n:.2f} ms per run")
        head = (
            "how",
            "chunk",
            "wall s",
            "fixed s",
            "sim ms/run",
            "chunk ms/run",
            "write ms/run",
            "store ms/run",
            "sched ms/run",
            "store/sim",
            "sched/sim",
        )
        widths = (34, 5, 7, 7, 10, 12, 12, 12, 12, 9, 9)
        print(
            " ".join(
                f"{h:{'<' if i == 0 else '>'}{w}s}"
                for i, (h, w) in enumerate(zip(head, widths, strict=True))
            )
        )
        for label, parallel, s, _ in rows:
            sim_run = s.sim_s / n  # per run, on one worker
            store = (s.compute_s - s.sim_s + s.write_s) / n  # tables, classes, Parquet
            if s.where == "local":
                sched = 0.0
            else:  # what the wall time holds beyond setup and the workers' own chunk time
                fixed = s.setup_s + s.teardown_s
                sched = max(s.wall_s - fixed - s.compute_s / parallel - s.write_s, 0.0) / n
            print(
                f"{label:34s} {s.chunk_size:5d} {s.wall_s:7.2f} {s.setup_s + s.teardown_s:7.2f} "
                f"{1e3 * sim_run:10.2f} "
                f"{1e3 * (s.compute_s - s.sim_s) / n:12.3f} {1e3 * s.write_s / n:12.3f} "
                f"{1e3 * store:12.3f} {1e3 * sched:12.3f} {store / sim_run:9.3f} "
                f"{sched / sim_run:9.3f}"
            )
        print("stored tables the same bits in every row:", "yes" if same else "NO")
        print(
            "sim: time inside simulate_batch; chunk: building runs, cycle tables and classes; "
            "write: the chunk files and the consolidation; store: chunk + write; sched: wall "
            "time beyond setup, the workers' chunk time (divided by the workers) and the "
            "client's writes; fixed: cluster start, version check, "
            "warm-up and teardown, once per sweep"
        )
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
