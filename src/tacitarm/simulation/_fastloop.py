"""The compiled closed loop: plant, built-in controller, line target and recording.

One call runs the whole simulation in machine code, with no Python-level
work and no allocation per step. The plant enters only through the engine's
step kernel and its constants; the controller kernel receives only the
observation (angles, velocities, endpoint, Jacobian, target).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tacitarm.arm.kinematics import endpoint_jacobian_kernel, trig_kernel
from tacitarm.controllers._kernels import task_space_kernel
from tacitarm.engines.native._kernels import step_kernel

OK = 0
NONFINITE = 1
TOO_FAST = 2


@njit(cache=True, nogil=True)
def closed_loop(
    lengths, H, G, inertia, gravity, integrator, dt, n_steps, q, qd,
    k, A, B, C, neutral, learn,
    amp, mid, omega, phase,
    max_speed,
    out_q, out_qd, out_p, out_r, out_fb, out_ff, status,
):  # fmt: skip  # pragma: no cover - compiled
    """Run ``n_steps`` steps from ``q``, ``qd`` (updated in place to the final state).

    Row ``j`` of each output holds the state at ``t = j dt`` and the torques
    held over ``[j dt, (j + 1) dt)``. ``status`` receives ``(code, step, joint)``:
    code 0 when the run finished, 1 when a state became non-finite, 2 when a
    joint speed exceeded ``max_speed`` [rad/s], with ``step`` the number of
    steps completed and ``joint`` the first offending joint.
    """
    n = q.shape[0]
    s = np.empty(n)
    c = np.empty(n)
    p = np.empty(2)
    r = np.empty(2)
    jac = np.empty((2, n))
    integral = np.zeros(n)
    fb = np.empty(n)
    ff = np.empty(n)
    tau = np.empty(n)
    scratch = np.empty((9, n))
    work = np.empty((n + 2, n))
    status[0] = OK
    status[1] = n_steps
    status[2] = -1
    for j in range(n_steps):
        t = j * dt
        trig_kernel(q, s, c)
        endpoint_jacobian_kernel(lengths, s, c, p, jac)
        sn = math.sin(omega * t + phase)
        r[0] = mid[0] + sn * amp[0]
        r[1] = mid[1] + sn * amp[1]
        task_space_kernel(q, qd, p, r, jac, k, A, B, C, neutral, learn, dt, integral, fb, ff)
        for i in range(n):
            tau[i] = fb[i] + ff[i]
            out_q[j, i] = q[i]
            out_qd[j, i] = qd[i]
            out_fb[j, i] = fb[i]
            out_ff[j, i] = ff[i]
        out_p[j, 0] = p[0]
        out_p[j, 1] = p[1]
        out_r[j, 0] = r[0]
        out_r[j, 1] = r[1]
        step_kernel(H, G, inertia, gravity, integrator, dt, q, qd, tau, s, c, scratch, work)
        for i in range(n):
            if not (math.isfinite(q[i]) and math.isfinite(qd[i])):
                status[0] = NONFINITE
                status[1] = j + 1
                status[2] = i
                return
            if abs(qd[i]) > max_speed:
                status[0] = TOO_FAST
                status[1] = j + 1
                status[2] = i
                return
