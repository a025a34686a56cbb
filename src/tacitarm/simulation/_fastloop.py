"""The compiled closed loop: plant, built-in controller, line target and recording.

One call runs the whole simulation in machine code, with no Python-level
work and no allocation per step. The plant enters only through the engine's
step kernel and its constants; the controller kernel receives only the
observation (angles, velocities, endpoint, Jacobian, target).

Arguments travel in groups (numba tuples):

``plant = (H, G, inertia, gravity)``
    the engine's constants (see :mod:`tacitarm.engines.native._kernels`);
``gains = (k, A, B, C, neutral, learn)``
    the controller's (see :mod:`tacitarm.controllers._kernels`);
``target = (amplitude, midpoint, omega, phase)``
    the line task's: ``r = midpoint + amplitude sin(omega t + phase)``;
``out = (out_joint, out_task)``
    the records: ``out_joint`` of shape ``(4, N, n)`` holds angles,
    velocities, feedback and feedforward torques, ``out_task`` of shape
    ``(2, N, 2)`` endpoint and target. Row ``j`` holds the state at
    ``t = j dt`` and the torques held over ``[j dt, (j + 1) dt)``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tacitarm.arm.kinematics import endpoint_jacobian_kernel, trig_kernel
from tacitarm.controllers._kernels import task_space_kernel
from tacitarm.engines.native._kernels import RK4, SEMI_IMPLICIT_EULER, step_kernel

OK = 0
NONFINITE = 1
TOO_FAST = 2
#: Steps between exact evaluations of the target's sine.
RESYNC = 1024


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def loop_buffers(n, omega, dt):  # pragma: no cover - compiled
    """Per-run scratch: ``(s, c, p, r, jac, integral, fb, ff, tau, osc)``."""
    osc = np.empty(4)
    osc[2] = math.sin(omega * dt)
    osc[3] = math.cos(omega * dt)
    return (np.empty(n), np.empty(n), np.empty(2), np.empty(2), np.empty((2, n)),
            np.zeros(n), np.empty(n), np.empty(n), np.empty(n), osc)  # fmt: skip


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def observe_control_record(n, j, dt, lengths, q, qd, buffers, gains, target, out):
    """Step ``j``: kinematics, target, controller, and the record of row ``j``.

    Leaves sin/cos of the absolute angles of ``q`` in ``s``, ``c`` and the
    applied torque in ``tau`` (both in ``buffers``).
    """  # pragma: no cover - compiled
    s, c, p, r, jac, integral, fb, ff, tau, osc = buffers
    k, A, B, C, neutral, learn = gains
    amp, mid, omega, phase = target
    out_joint, out_task = out
    trig_kernel(n, q, s, c)
    endpoint_jacobian_kernel(n, lengths, s, c, p, jac)
    # The target's sine advances by an exact rotation of (sin, cos) each step and is
    # recomputed every RESYNC steps: it agrees with sin(omega t + phase) to ~1e-15
    # and saves a sine per step (about a tenth of the loop's time).
    if j % RESYNC == 0:
        arg = omega * (j * dt) + phase
        osc[0] = math.sin(arg)
        osc[1] = math.cos(arg)
    else:
        s0 = osc[0]
        c0 = osc[1]
        osc[0] = s0 * osc[3] + c0 * osc[2]
        osc[1] = c0 * osc[3] - s0 * osc[2]
    sn = osc[0]
    r[0] = mid[0] + sn * amp[0]
    r[1] = mid[1] + sn * amp[1]
    task_space_kernel(n, q, qd, p, r, jac, k, A, B, C, neutral, learn, dt, integral, fb, ff)
    for i in range(n):
        tau[i] = fb[i] + ff[i]
        out_joint[0, j, i] = q[i]
        out_joint[1, j, i] = qd[i]
        out_joint[2, j, i] = fb[i]
        out_joint[3, j, i] = ff[i]
    out_task[0, j, 0] = p[0]
    out_task[0, j, 1] = p[1]
    out_task[1, j, 0] = r[0]
    out_task[1, j, 1] = r[1]


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def state_ok(n, j, q, qd, max_speed, status):  # pragma: no cover - compiled
    """Check the state after step ``j``; on divergence fill ``status`` and return False.

    ``status`` receives ``(code, steps completed, joint)``: code 1 when a state
    became non-finite (the first such joint), 2 when a joint speed exceeded
    ``max_speed`` [rad/s] (the fastest joint).
    """
    fastest = 0
    for i in range(n):
        if not (math.isfinite(q[i]) and math.isfinite(qd[i])):
            status[0] = NONFINITE
            status[1] = j + 1
            status[2] = i
            return False
        if abs(qd[i]) > abs(qd[fastest]):
            fastest = i
    if abs(qd[fastest]) > max_speed:
        status[0] = TOO_FAST
        status[1] = j + 1
        status[2] = fastest
        return False
    return True


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _run(n, integrator, lengths, plant, dt, n_steps, q, qd, gains, target, max_speed, out,
         status):  # fmt: skip  # pragma: no cover - compiled
    """Run ``n_steps`` steps from ``q``, ``qd`` (updated in place to the final state)."""
    H, G, inertia, gravity = plant
    buffers = loop_buffers(n, target[2], dt)
    s, c = buffers[0], buffers[1]
    tau = buffers[8]
    scratch = np.empty((9, n))
    work = np.empty((n + 3, n))
    status[0] = OK
    status[1] = n_steps
    status[2] = -1
    for j in range(n_steps):
        observe_control_record(n, j, dt, lengths, q, qd, buffers, gains, target, out)
        step_kernel(n, H, G, inertia, gravity, integrator, dt, q, qd, tau, s, c, scratch, work)
        if not state_ok(n, j, q, qd, max_speed, status):
            return


# One compiled entry point per integrator, specialised for the paper's n = 3 and
# generic for other n: the compiler then sees n and the integrator as constants
# and unrolls the short joint loops (about twice as fast as the generic body).
# Each is compiled on its first use only, and cached on disk.
@njit(cache=True, nogil=True, error_model="numpy")
def _loop_euler_3(n, lengths, plant, dt, n_steps, q, qd, gains, target, max_speed, out, status):
    """Semi-implicit Euler, three joints."""  # pragma: no cover - compiled
    _run(3, SEMI_IMPLICIT_EULER, lengths, plant, dt, n_steps, q, qd, gains, target, max_speed,
         out, status)  # fmt: skip


@njit(cache=True, nogil=True, error_model="numpy")
def _loop_rk4_3(n, lengths, plant, dt, n_steps, q, qd, gains, target, max_speed, out, status):
    """RK4, three joints."""  # pragma: no cover - compiled
    _run(3, RK4, lengths, plant, dt, n_steps, q, qd, gains, target, max_speed, out, status)


@njit(cache=True, nogil=True, error_model="numpy")
def _loop_euler_n(n, lengths, plant, dt, n_steps, q, qd, gains, target, max_speed, out, status):
    """Semi-implicit Euler, any number of joints."""  # pragma: no cover - compiled
    _run(n, SEMI_IMPLICIT_EULER, lengths, plant, dt, n_steps, q, qd, gains, target, max_speed,
         out, status)  # fmt: skip


@njit(cache=True, nogil=True, error_model="numpy")
def _loop_rk4_n(n, lengths, plant, dt, n_steps, q, qd, gains, target, max_speed, out, status):
    """RK4, any number of joints."""  # pragma: no cover - compiled
    _run(n, RK4, lengths, plant, dt, n_steps, q, qd, gains, target, max_speed, out, status)


def closed_loop(n, integrator, lengths, plant, dt, n_steps, q, qd, gains, target, max_speed,
                out, status):  # fmt: skip
    """Run the compiled closed loop (arguments in the module docstring)."""
    if integrator == SEMI_IMPLICIT_EULER:
        fn = _loop_euler_3 if n == 3 else _loop_euler_n
    else:
        fn = _loop_rk4_3 if n == 3 else _loop_rk4_n
    fn(n, lengths, plant, dt, n_steps, q, qd, gains, target, max_speed, out, status)
