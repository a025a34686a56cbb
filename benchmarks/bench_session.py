"""Benchmark of the step-wise session and the Gymnasium environments, beside Reacher-v5.

    python benchmarks/bench_session.py [--threads 2] [--lanes 1024] [--repeat 3]

Prints a table of measured figures (the best of ``--repeat`` timings each,
after a warm-up that compiles):

* ``Session.advance`` of one lane: a call of 0 steps (the overhead of a call)
  and of one control interval (10 steps of 1 ms), and the overhead above the
  physics (the interval's time minus 10 steps of a whole run);
* the native vector env (:class:`tacitarm.envs.ReachVectorEnv`) of N lanes at
  a 10 ms control interval: microseconds per env-step (a call divided by N);
* a single ``tacitarm/LineReach-v0`` step (a Python env, 10 physics steps);
* Gymnasium's own ``Reacher-v5`` (MuJoCo, 2 physics steps an env-step): a
  single ``env.step`` and a step of ``make_vec(..., num_envs=64,
  vectorization_mode="sync")`` per env-step, where ``gymnasium[mujoco]`` is
  installed (the ``bench`` extra), and the ratios the issue asks for.
"""

from __future__ import annotations

import argparse
import os
import time
import warnings

import numpy as np

import tacitarm as ta


def best(fn, count: int, repeat: int) -> float:
    """Seconds per call of ``fn``, the best of ``repeat`` runs of ``count`` calls."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(count):
            fn()
        times.append((time.perf_counter() - t0) / count)
    return min(times)


def reacher(repeat: int) -> tuple[float | None, float | None, str]:
    try:
        import gymnasium as gym

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env = gym.make("Reacher-v5")
            venv = gym.make_vec("Reacher-v5", num_envs=64, vectorization_mode="sync")
    except Exception as exc:  # any missing piece of gymnasium[mujoco]
        return None, None, f"Reacher-v5 not available ({type(exc).__name__}: {exc})"
    env.reset(seed=0)
    act = env.action_space.sample() * 0.0

    def single():
        _, _, te, tr, _ = env.step(act)
        if te or tr:
            env.reset()

    venv.reset(seed=0)
    vact = np.zeros(venv.action_space.shape, dtype=venv.action_space.dtype)
    single_s = best(single, 2000, repeat)
    vec_s = best(lambda: venv.step(vact), 200, repeat) / 64
    return single_s, vec_s, ""


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--lanes", type=int, default=1024)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    import gymnasium as gym

    import tacitarm.envs  # registers the ids

    spec = ta.RunSpec.from_dict({"controller": "tacit", "duration_s": 70.0})
    one = ta.Session(spec, threads=1)
    one.advance(10)
    call0 = best(lambda: one.advance(0), 20000, args.repeat)
    call10 = best(lambda: one.advance(10), 20000, args.repeat)
    whole = ta.simulate_batch([spec], threads=1)  # warm
    t0 = time.perf_counter()
    for _ in range(args.repeat):
        whole = ta.simulate_batch([spec], threads=1)
    per_step = (time.perf_counter() - t0) / args.repeat / 70000
    del whole

    venv = tacitarm.envs.ReachVectorEnv(num_envs=args.lanes, threads=args.threads)
    venv.reset(seed=0)
    zeros = np.zeros((args.lanes, 3))
    venv.step(zeros)
    vec = best(lambda: venv.step(zeros), 200, args.repeat) / args.lanes

    env = gym.make("tacitarm/LineReach-v0")
    env.reset(seed=0)
    act = np.zeros(3)

    def single():
        _, _, te, tr, _ = env.step(act)
        if te or tr:
            env.reset()

    single_s = best(single, 5000, args.repeat)
    r_single, r_vec, why = reacher(args.repeat)

    rows = [
        ("machine", f"{os.cpu_count()} CPUs, {args.threads} threads"),
        ("Session.advance(0), one lane", f"{call0 * 1e6:.2f} us"),
        ("Session.advance(10), one lane", f"{call10 * 1e6:.2f} us"),
        ("10 steps of a whole 70 s run", f"{10 * per_step * 1e6:.2f} us"),
        ("overhead of a control interval", f"{(call10 - 10 * per_step) * 1e6:.2f} us"),
        (f"vector env, {args.lanes} lanes, per env-step", f"{vec * 1e6:.3f} us"),
        ("LineReach-v0 single env.step", f"{single_s * 1e6:.2f} us"),
    ]
    if r_single is None:
        rows.append(("Reacher-v5", why))
    else:
        rows += [
            ("Reacher-v5 single env.step", f"{r_single * 1e6:.2f} us"),
            ("Reacher-v5 sync vector of 64, per env-step", f"{r_vec * 1e6:.2f} us"),
            ("Reacher sync 64 / tacitarm vector (x fewer us)", f"{r_vec / vec:.0f}"),
            ("LineReach single / Reacher single", f"{single_s / r_single:.2f}"),
        ]
    width = max(len(a) for a, _ in rows)
    print(f"{'measure':<{width}}  value")
    for a, b in rows:
        print(f"{a:<{width}}  {b}")


if __name__ == "__main__":
    main()
