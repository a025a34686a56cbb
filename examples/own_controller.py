"""A controller of your own on the compiled loop: task-space PD with velocity feedforward.

Run with ``python examples/own_controller.py``. The controller supplies its
law twice: :meth:`compute` in numpy (the plain-Python loop) and
:meth:`kernel`, a numba function with the controller signature of
:mod:`tacitarm.kernel`, which the generated loop calls at machine speed. A
parity test (tests/test_kernels.py) ties the two.
"""

from __future__ import annotations

import numpy as np
from numba import njit

import tacitarm as ta


@njit(nogil=True, inline="always")
def damped_tracking_step(n, t, dt, q, qd, p, jac, r, rd, rdd, params, state, fb, ff):
    """``fb = J^T (k (r - p) + kd (rd - J qd)) - b qd`` [N m]; no feedforward."""
    k, kd, b = params
    vx = 0.0
    vy = 0.0
    for i in range(n):
        vx += jac[0, i] * qd[i]
        vy += jac[1, i] * qd[i]
    fx = k * (r[0] - p[0]) + kd * (rd[0] - vx)
    fy = k * (r[1] - p[1]) + kd * (rd[1] - vy)
    for i in range(n):
        fb[i] = jac[0, i] * fx + jac[1, i] * fy - b * qd[i]
        ff[i] = 0.0


class DampedTracking(ta.Controller):
    """Task-space PD on the endpoint with the target's velocity fed forward.

    Parameters
    ----------
    k : float
        Task-space stiffness [N/m].
    kd : float
        Task-space damping [N s/m].
    b : float
        Joint damping [N m s/rad].
    """

    def __init__(self, k: float = 20.0, kd: float = 2.0, b: float = 0.01) -> None:
        self.k, self.kd, self.b = float(k), float(kd), float(b)

    def compute(self, obs: ta.Observation) -> ta.ControlOutput:
        jac = obs.jacobian
        force = self.k * (obs.target - obs.endpoint) + self.kd * (
            obs.target_velocity - jac @ obs.qd
        )
        return ta.ControlOutput(jac.T @ force - self.b * obs.qd, np.zeros_like(obs.q))

    def kernel(self) -> ta.Kernel:
        return ta.Kernel(damped_tracking_step, (self.k, self.kd, self.b))

    def describe(self) -> dict:
        return {**super().describe(), "k": self.k, "kd": self.kd, "b": self.b}


if __name__ == "__main__":
    from tacitarm.paper import START_POSTURE, paper_arm, paper_task

    res = ta.simulate(paper_arm(0.5), DampedTracking(), paper_task(), START_POSTURE, duration=20.0)
    m = ta.cycle_metrics(res)
    print(
        f"path: {res.settings['path']}; last cycle: error {m.error_rms[-1]:.3f} m, "
        f"energy {m.energy[-1]:.2f} J"
    )
