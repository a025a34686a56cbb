"""Speed of the core: the paper's 70 s run at 1 ms, on the compiled and plain-Python paths.

Run with ``python benchmarks/bench_core.py``. Prints a table of measured figures:
wall time per run (median of repeats, after compilation), steps per second,
the first-call compile time (in a fresh process with an empty cache), the
warm-cache start-up, a plain-Python controller, and ``tacitarm reproduce
table1`` end to end from process start.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from tacitarm import Controller, ControlOutput, simulate
from tacitarm.paper import START_POSTURE, make_controller, paper_arm, paper_task


class PythonTacit(Controller):
    """Eq. 2 written as a user would, in plain Python and numpy."""

    def __init__(self, k=20.0, A=(0.0, 0.0, 0.05), B=0.01, C=0.15):
        self.k, self.A, self.B, self.C = k, np.array(A), B, C
        self.neutral = np.array(START_POSTURE)
        self.integral_ = np.zeros(3)

    def reset(self):
        self.integral_ = np.zeros(3)

    def compute(self, obs):
        fb = (
            -self.k * obs.jacobian.T @ (obs.endpoint - obs.target)
            - self.A * (obs.q - self.neutral)
            - self.B * obs.qd
        )
        ff = self.C * self.integral_
        self.integral_ = self.integral_ + fb * obs.dt
        return ControlOutput(fb, ff)


ARM, TASK, TACIT = paper_arm(0.5), paper_task(), make_controller("tacit")


def run(integrator: str, controller=None):
    """The paper's 70 s run; parameters are built once, simulate resets the controller."""
    ctrl = controller if controller is not None else TACIT
    return simulate(ARM, ctrl, TASK, START_POSTURE, duration=70.0, integrator=integrator)


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def fresh_process(code: str, env: dict | None = None) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, env=env, capture_output=True)
    return time.perf_counter() - t0


def mujoco_rows(repeats: int) -> list[tuple[str, float, str]]:
    """The same run on MuJoCo, its ratio to native, and our overhead per MuJoCo step."""
    try:
        import mujoco
        from numba import njit

        from tacitarm.engines.mujoco import MujocoEngine
        from tacitarm.engines.mujoco._kernels import _mj_step, _voidptr
    except ImportError:
        return [("MuJoCo: not installed", float("nan"), "-")]

    @njit
    def raw_steps(m, d, n):  # MuJoCo's own step, called from machine code
        for _ in range(n):
            _mj_step(_voidptr(m), _voidptr(d))

    rows = []
    for integ in ("semi_implicit_euler", "rk4"):
        t0 = time.perf_counter()
        run_mj = lambda i=integ: simulate(  # noqa: E731
            paper_arm(0.5),
            make_controller("tacit"),
            paper_task(),
            START_POSTURE,
            duration=70.0,
            integrator=i,
            engine="mujoco",
        )
        run_mj()
        first = time.perf_counter() - t0
        t_mj = median_time(run_mj, max(5, repeats // 3))
        t_nat = median_time(lambda i=integ: run(i), repeats)
        eng = MujocoEngine(paper_arm(0.5), 1e-3, integ)
        raw_steps(eng.model._address, eng.data._address, 10)
        # the arm hanging at rest with no torque: the state stays finite and typical

        def raw(e=eng):
            e.reset(np.zeros(3), np.zeros(3))
            raw_steps(e.model._address, e.data._address, 70_000)

        t_raw = median_time(raw, 9)
        rows += [
            (f"MuJoCo 70 s run, {integ}, first call in this process (cache warm)", first, "s"),
            (f"MuJoCo 70 s run, {integ}, compiled loop (median)", t_mj * 1e3, "ms"),
            (f"  MuJoCo / native time ratio, {integ}", t_mj / t_nat, "x"),
            (f"  MuJoCo's own mj_step, {integ}", t_raw / 70_000 * 1e6, "us"),
            (f"  our overhead per MuJoCo step, {integ}", (t_mj - t_raw) / 70_000 * 1e6, "us"),
        ]
    del mujoco
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=21)
    ap.add_argument("--python-repeats", type=int, default=3)
    args = ap.parse_args()
    rows = []
    steps = 70_000
    first = "from tacitarm.paper import scenario; scenario('tacit-0.5kg').run()"
    first_mj = "from tacitarm.paper import scenario; scenario('tacit-0.5kg').run(engine='mujoco')"
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "TACITARM_CACHE_DIR": cache, "NUMBA_CACHE_DIR": cache}
        cold = fresh_process(first, env)
        warm_same_cache = fresh_process(first, env)
        cold_mj = fresh_process(first_mj, env)
        warm_mj = fresh_process(first_mj, env)
    rows.append(("first call in a fresh process, empty compile cache", cold, "s"))
    rows.append(("first call in a fresh process, warm compile cache", warm_same_cache, "s"))
    rows.append(("MuJoCo: first call in a fresh process, empty compile cache", cold_mj, "s"))
    rows.append(("MuJoCo: first call in a fresh process, warm compile cache", warm_mj, "s"))
    run("semi_implicit_euler")
    run("rk4")  # compile both outside the timings
    for integ in ("semi_implicit_euler", "rk4"):
        t = median_time(lambda i=integ: run(i), args.repeats)
        rows.append(
            (f"70 s run at 1 ms, {integ}, compiled (median of {args.repeats})", t * 1e3, "ms")
        )
        rows.append((f"  steps per second, {integ}", steps / t, "steps/s"))
    tpy = median_time(lambda: run("semi_implicit_euler", PythonTacit()), args.python_repeats)
    tbuiltin_py = median_time(
        lambda: simulate(
            paper_arm(0.5),
            make_controller("tacit"),
            paper_task(),
            START_POSTURE,
            duration=70.0,
            compiled=False,
        ),
        args.python_repeats,
    )
    teuler = next(r for r in rows if "semi_implicit_euler, compiled" in r[0])[1] / 1e3
    rows.append(
        (f"70 s run, plain-Python user controller (median of {args.python_repeats})", tpy, "s")
    )
    rows.append(("  slowdown of the plain-Python path vs compiled", tpy / teuler, "x"))
    rows.append(("  per step, plain-Python path", tpy / steps * 1e6, "us"))
    rows.append(("70 s run, built-in controller forced onto the Python path", tbuiltin_py, "s"))
    rows += mujoco_rows(args.repeats)
    cli = [
        sys.executable,
        "-m",
        "tacitarm.cli",
        "reproduce",
        "table1",
        "--out",
        tempfile.mkdtemp(),
    ]
    subprocess.run(cli, check=True, capture_output=True)  # warm the cache of this checkout
    t_cli = median_time(lambda: subprocess.run(cli, check=True, capture_output=True), 5)
    rows.append(("tacitarm reproduce table1, from process start (median of 5)", t_cli, "s"))
    try:
        import casadi  # noqa: F401
        import matplotlib  # noqa: F401
    except ImportError:
        rows.append(("tacitarm reproduce all: casadi or matplotlib missing", float("nan"), "-"))
    else:
        everything = [
            sys.executable,
            "-m",
            "tacitarm.cli",
            "reproduce",
            "all",
            "--out",
            tempfile.mkdtemp(),
        ]
        t0 = time.perf_counter()
        subprocess.run(everything, check=True, capture_output=True)
        rows.append(
            (
                "tacitarm reproduce all (tables, figures, report), from process start",
                time.perf_counter() - t0,
                "s",
            )
        )

    width = max(len(r[0]) for r in rows)
    print(f"{'measure':<{width}}  {'value':>12}  unit")
    print("-" * (width + 22))
    for name, value, unit in rows:
        print(f"{name:<{width}}  {value:>12.4g}  {unit}")


if __name__ == "__main__":
    main()
