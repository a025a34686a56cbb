"""Compiled kernel of the task-space feedback family (eqs. 1 and 2 of the paper).

The kernel follows the controller signature of :mod:`tacitarm.kernel`.
"""

from __future__ import annotations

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
