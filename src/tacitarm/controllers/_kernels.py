"""Compiled kernels of the task-space feedback family (eqs. 1 and 2 of the paper).

The kernels follow the controller signature of :mod:`tacitarm.kernel`:
:func:`task_space_step` (eqs. 1 and 2) and :func:`replay_step` (a torque
table replayed as feedforward, with eq. 1 by :func:`task_space_step`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from tacitarm.kernel import fma


@njit(nogil=True, error_model="numpy", inline="always")
def task_space_step(n, t, dt, q, qd, p, jac, r, rd, rdd, params, state, fb, ff):
    """One control step of eq. 1 (``learn = False``) or eq. 2 (``learn = True``).

    ``params = (k, A, B, C, neutral, learn)``, ``state = (integral,)``.

    ``fb = -J^T k (p - r) - A (q - neutral) - B qd`` [N m];
    ``ff = C * integral`` [N m] when learning, else zero, where ``integral`` is
    the integral of ``fb`` up to (not including) this step [N m s]; the
    integral is then advanced by ``fb * dt``. Allocation-free.
    """  # pragma: no cover - compiled
    k, A, B, C, neutral, learn = params
    integral = state[0]
    dx = p[0] - r[0]
    dy = p[1] - r[1]
    for i in range(n):
        e = fma(jac[0, i], dx, jac[1, i] * dy)  # (J^T (p - r))_i
        f = fma(-k, e, fma(-A[i], q[i] - neutral[i], -(B[i] * qd[i])))
        fb[i] = f
        ff[i] = C[i] * integral[i] if learn else 0.0
        integral[i] = fma(f, dt, integral[i])


@njit(nogil=True, error_model="numpy", inline="always")
def replay_step(n, t, dt, q, qd, p, jac, r, rd, rdd, params, state, fb, ff):
    """One control step of the torque-table replay: the table as ``ff``, eq. 1 as ``fb``.

    ``params = (k, A, B, C, neutral, torques, q_ref, qd_ref, period, about_orbit)``
    (``torques``, ``q_ref`` and ``qd_ref`` of shape ``(K, n)``), ``state =
    (integral, angle_ref, velocity_dev)``, three work arrays of shape ``(n,)``
    that hold nothing between steps (the controller learns nothing; the kernel
    names no state).

    Interval ``k`` of the table and the fraction ``f`` of it at time ``t`` are
    those of :meth:`tacitarm.controllers.replay.FeedforwardReplayController.compute`,
    operation for operation; ``ff = torques[k]`` [N m]. The feedback is eq. 1
    by :func:`task_space_step` (the one compiled law, not written again here):
    about the neutral posture and rest, or with ``about_orbit`` about the
    reference orbit linear between nodes ``k`` and ``k + 1``, given to it as
    the posture ``angle_ref`` and the velocity ``qd - qd_ref(t)``.
    Allocation-free.
    """  # pragma: no cover - compiled
    k, A, B, C, neutral, torques, q_ref, qd_ref, period, about_orbit = params
    integral, angle_ref, velocity_dev = state
    K = torques.shape[0]
    phase = (t % period) / period * K
    whole = np.floor(phase + 1e-9)
    row = int(whole) % K
    if about_orbit:
        f = phase - whole
        nxt = (row + 1) % K
        for i in range(n):
            angle_ref[i] = (1 - f) * q_ref[row, i] + f * q_ref[nxt, i]
            velocity_dev[i] = qd[i] - ((1 - f) * qd_ref[row, i] + f * qd_ref[nxt, i])
    else:
        for i in range(n):
            angle_ref[i] = neutral[i]
            velocity_dev[i] = qd[i]
    gains = (k, A, B, C, angle_ref, False)
    task_space_step(n, t, dt, q, velocity_dev, p, jac, r, rd, rdd, gains, (integral,), fb, ff)
    for i in range(n):
        ff[i] = torques[row, i]
