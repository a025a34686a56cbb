"""Compiled kernel of the task-space feedback family (eqs. 1 and 2 of the paper)."""

from __future__ import annotations

from numba import njit


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def task_space_kernel(n, q, qd, p, target, jac, k, A, B, C, neutral, learn, dt, integral, fb, ff):
    """One control step of eq. 1 (``learn = False``) or eq. 2 (``learn = True``).

    ``fb = -J^T k (p - target) - A (q - neutral) - B qd`` [N m];
    ``ff = C * integral`` [N m] when learning, else zero, where ``integral`` is
    the integral of ``fb`` up to (not including) this step [N m s]; the
    integral is then advanced by ``fb * dt``. Allocation-free.
    """  # pragma: no cover
    dx = p[0] - target[0]
    dy = p[1] - target[1]
    for i in range(n):
        f = -k * (jac[0, i] * dx + jac[1, i] * dy) - A[i] * (q[i] - neutral[i]) - B[i] * qd[i]
        fb[i] = f
        ff[i] = C[i] * integral[i] if learn else 0.0
        integral[i] += f * dt
