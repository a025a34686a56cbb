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
from tacitarm.engines.native._kernels import RK4, SEMI_IMPLICIT_EULER, step_kernel

OK = 0
NONFINITE = 1
TOO_FAST = 2
#: Steps between exact evaluations of the target's sine.
RESYNC = 1024


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def observe_control_record(
    n,
    j,
    dt,
    lengths,
    q,
    qd,
    s,
    c,
    p,
    r,
    jac,
    k,
    A,
    B,
    C,
    neutral,
    learn,
    amp,
    mid,
    omega,
    phase,
    osc,
    integral,
    fb,
    ff,
    tau,
    out_joint,
    out_task,
):  # pragma: no cover - compiled
    """Step ``j``: kinematics, target, controller, and the record of row ``j``.

    Leaves sin/cos of the absolute angles of ``q`` in ``s``, ``c`` and the
    applied torque in ``tau``.
    """
    t = j * dt
    trig_kernel(n, q, s, c)
    endpoint_jacobian_kernel(n, lengths, s, c, p, jac)
    # The target's sine advances by an exact rotation of (sin, cos) each step and is
    # recomputed every RESYNC steps: it agrees with sin(omega t + phase) to ~1e-15
    # and saves a sine per step (about a tenth of the loop's time).
    if j % RESYNC == 0:
        arg = omega * t + phase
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
    """Check the state after step ``j``; on divergence fill ``status`` and return False."""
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
def _run(
    n,
    lengths,
    H,
    G,
    inertia,
    gravity,
    integrator,
    dt,
    n_steps,
    q,
    qd,
    k,
    A,
    B,
    C,
    neutral,
    learn,
    amp,
    mid,
    omega,
    phase,
    max_speed,
    out_joint,
    out_task,
    status,
):  # pragma: no cover - compiled
    """Run ``n_steps`` steps from ``q``, ``qd`` (updated in place to the final state).

    Row ``j`` of each output holds the state at ``t = j dt`` and the torques
    held over ``[j dt, (j + 1) dt)``: ``out_joint`` (shape ``(4, N, n)``) holds
    angles, velocities, feedback and feedforward torques, ``out_task`` (shape
    ``(2, N, 2)``) endpoint and target. ``status`` receives ``(code, step, joint)``:
    code 0 when the run finished, 1 when a state became non-finite, 2 when a
    joint speed exceeded ``max_speed`` [rad/s], with ``step`` the number of
    steps completed and ``joint`` the first non-finite or the fastest joint.
    """
    s = np.empty(n)
    c = np.empty(n)
    p = np.empty(2)
    r = np.empty(2)
    jac = np.empty((2, n))
    integral = np.zeros(n)
    fb = np.empty(n)
    ff = np.empty(n)
    tau = np.empty(n)
    osc = np.empty(4)
    osc[2] = math.sin(omega * dt)
    osc[3] = math.cos(omega * dt)
    scratch = np.empty((9, n))
    work = np.empty((n + 3, n))
    status[0] = OK
    status[1] = n_steps
    status[2] = -1
    for j in range(n_steps):
        observe_control_record(
            n,
            j,
            dt,
            lengths,
            q,
            qd,
            s,
            c,
            p,
            r,
            jac,
            k,
            A,
            B,
            C,
            neutral,
            learn,
            amp,
            mid,
            omega,
            phase,
            osc,
            integral,
            fb,
            ff,
            tau,
            out_joint,
            out_task,
        )
        step_kernel(n, H, G, inertia, gravity, integrator, dt, q, qd, tau, s, c, scratch, work)
        if not state_ok(n, j, q, qd, max_speed, status):
            return


# One compiled entry point per integrator, specialised for the paper's n = 3 and
# generic for other n: the compiler then sees n and the integrator as constants
# and unrolls the short joint loops (about twice as fast as the generic body).
# Each is compiled on its first use only, and cached on disk.
# fmt: off
@njit(cache=True, nogil=True, error_model="numpy")
def _loop_euler_3(n, lengths, H, G, inertia, gravity, integrator, dt, n_steps, q, qd, k, A, B,
                  C, neutral, learn, amp, mid, omega, phase, max_speed, out_joint, out_task,
                  status):  # pragma: no cover - compiled
    """Semi-implicit Euler, three joints."""
    _run(3, lengths, H, G, inertia, gravity, SEMI_IMPLICIT_EULER, dt, n_steps, q, qd, k, A, B,
         C, neutral, learn, amp, mid, omega, phase, max_speed, out_joint, out_task, status)


@njit(cache=True, nogil=True, error_model="numpy")
def _loop_rk4_3(n, lengths, H, G, inertia, gravity, integrator, dt, n_steps, q, qd, k, A, B,
                C, neutral, learn, amp, mid, omega, phase, max_speed, out_joint, out_task,
                status):  # pragma: no cover - compiled
    """RK4, three joints."""
    _run(3, lengths, H, G, inertia, gravity, RK4, dt, n_steps, q, qd, k, A, B,
         C, neutral, learn, amp, mid, omega, phase, max_speed, out_joint, out_task, status)


@njit(cache=True, nogil=True, error_model="numpy")
def _loop_euler_n(n, lengths, H, G, inertia, gravity, integrator, dt, n_steps, q, qd, k, A, B,
                  C, neutral, learn, amp, mid, omega, phase, max_speed, out_joint, out_task,
                  status):  # pragma: no cover - compiled
    """Semi-implicit Euler, any number of joints."""
    _run(n, lengths, H, G, inertia, gravity, SEMI_IMPLICIT_EULER, dt, n_steps, q, qd, k, A, B,
         C, neutral, learn, amp, mid, omega, phase, max_speed, out_joint, out_task, status)


@njit(cache=True, nogil=True, error_model="numpy")
def _loop_rk4_n(n, lengths, H, G, inertia, gravity, integrator, dt, n_steps, q, qd, k, A, B,
                C, neutral, learn, amp, mid, omega, phase, max_speed, out_joint, out_task,
                status):  # pragma: no cover - compiled
    """RK4, any number of joints."""
    _run(n, lengths, H, G, inertia, gravity, RK4, dt, n_steps, q, qd, k, A, B,
         C, neutral, learn, amp, mid, omega, phase, max_speed, out_joint, out_task, status)
# fmt: on


def closed_loop(n, lengths, H, G, inertia, gravity, integrator, *rest):
    """Run the compiled closed loop; arguments as :func:`_run`."""
    if integrator == SEMI_IMPLICIT_EULER:
        fn = _loop_euler_3 if n == 3 else _loop_euler_n
    else:
        fn = _loop_rk4_3 if n == 3 else _loop_rk4_n
    fn(n, lengths, H, G, inertia, gravity, integrator, *rest)
