"""Compiled inverse kinematics of the planar chain: kinematic plans, not control.

Two plans are made outside every controller, from forward kinematics alone:

* :func:`dls_path`, the first guess of the optimal control's nodes: damped
  least squares node after node, pulled towards a posture in the Jacobian's
  null space;
* :func:`resolved_rate_path`, FEL (a)'s desired trajectory
  (:func:`tacitarm.experiments.contrasts.ik_desired`): resolved-rate inverse
  kinematics integrated with RK4.

Both were loops of small numpy operations, thousands of steps long (about
0.3 s and 0.8 s of a warm ``reproduce all``); compiled, each takes about a
millisecond (compiled once and cached on disk: about 1.5 s each in a cold
process). They use the loop's endpoint and Jacobian kernel
(:func:`~tacitarm.arm.kinematics.endpoint_jacobian_kernel`) and the identity
``(I - J^+ J) z = z - J^T (J J^T)^-1 J z``; a test compares each with the
numpy formula it replaced (:func:`tacitarm.experiments.contrasts.ik_rate`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tacitarm._jit import cached_njit
from tacitarm.arm.kinematics import endpoint_jacobian_kernel

__all__ = ["dls_path", "resolved_rate_path"]


@njit(nogil=True, error_model="numpy", inline="always")
def _trig(n, q, s, c):  # pragma: no cover - compiled
    """Sines and cosines of the absolute angles of ``q`` [rad], by libm.

    libm's, as in the numpy formulas these functions replaced (not the loop's
    polynomial :func:`~tacitarm.arm.kinematics.sincos`, within 1 ulp of it).
    """
    phi = 0.0
    for i in range(n):
        phi += q[i]
        s[i] = math.sin(phi)
        c[i] = math.cos(phi)


@njit(nogil=True, error_model="numpy", inline="always")
def _pinv_apply(n, jac, vx, vy, z, gain, damping, out):  # pragma: no cover - compiled
    """``out = J^+ v + gain (I - J^+ J) z`` with ``J^+ = J^T (J J^T + damping I)^-1``.

    ``jac`` is the endpoint Jacobian [m/rad], ``v = (vx, vy)`` an endpoint
    velocity [m/s] (or displacement [m]), ``z`` a joint-space vector [rad].
    """
    a = damping
    b = 0.0
    d = damping
    wx = 0.0
    wy = 0.0
    for i in range(n):
        a += jac[0, i] * jac[0, i]
        b += jac[0, i] * jac[1, i]
        d += jac[1, i] * jac[1, i]
        wx += jac[0, i] * z[i]
        wy += jac[1, i] * z[i]
    det = a * d - b * b
    # (J J^T)^-1 applied to v and to J z
    yx = (d * vx - b * vy) / det
    yy = (a * vy - b * vx) / det
    ux = (d * wx - b * wy) / det
    uy = (a * wy - b * wx) / det
    for i in range(n):
        null = z[i] - (jac[0, i] * ux + jac[1, i] * uy)
        out[i] = jac[0, i] * yx + jac[1, i] * yy + gain * null


# called four times an RK4 step and once a least-squares step: one compiled function,
# not inlined copies (a quarter of the compile time)
@njit(nogil=True, error_model="numpy")
def _plan_rate(
    n, L, q, r, rd, neutral, kappa, alpha, damping, z, s, c, p, jac, out
):  # pragma: no cover
    """``J^+ (rd + kappa (r - p)) + alpha (I - J^+ J)(neutral - q)`` at ``q`` [rad], into ``out``.

    The resolved rate [rad/s] for the target ``r`` [m] moving at ``rd`` [m/s]
    (``damping`` 0), or with ``rd`` 0 and ``kappa`` 1 a damped least-squares
    step [rad]; ``p`` is left holding the endpoint [m] at ``q``.
    """
    for i in range(n):
        z[i] = neutral[i] - q[i]
    _trig(n, q, s, c)
    endpoint_jacobian_kernel(n, L, s, c, p, jac)
    vx = rd[0] + kappa * (r[0] - p[0])
    vy = rd[1] + kappa * (r[1] - p[1])
    _pinv_apply(n, jac, vx, vy, z, alpha, damping, out)


@cached_njit(nogil=True, error_model="numpy")
def dls_path(L, targets, q_start, pull, damping, iterations, tol, out):  # pragma: no cover
    """Damped least-squares inverse kinematics node after node, into ``out``.

    At each node, up to ``iterations`` steps ``q += J^+ e + pull (I - J^+ J)
    (q_start - q)``, with ``e`` the endpoint's error to the node's target and
    ``J^+ = J^T (J J^T + damping I)^-1``; a node ends after the step whose
    ``|e|`` was below ``tol``. Each node starts from the last one's posture.

    Parameters
    ----------
    L : ndarray, shape (n,)
        Segment lengths [m].
    targets : ndarray, shape (N, 2)
        The nodes' endpoint targets [m].
    q_start : ndarray, shape (n,)
        The first node's start and the null-space pull's goal [rad].
    pull : float
        Share of the way to ``q_start`` taken in the null space each step [-].
    damping : float
        Added to the diagonal of ``J J^T`` [m^2].
    iterations : int
        Steps at most per node.
    tol : float
        Endpoint error [m] below which a node ends.
    out : ndarray, shape (N, n)
        Receives the nodes' postures [rad].
    """
    n = q_start.shape[0]
    q = q_start.copy()
    still = np.zeros(2)
    z = np.empty(n)
    step = np.empty(n)
    s = np.empty(n)
    c = np.empty(n)
    p = np.empty(2)
    jac = np.empty((2, n))
    for k in range(targets.shape[0]):
        for _ in range(iterations):
            _plan_rate(
                n, L, q, targets[k], still, q_start, 1.0, pull, damping, z, s, c, p, jac, step
            )
            ex = targets[k, 0] - p[0]
            ey = targets[k, 1] - p[1]
            for i in range(n):
                q[i] += step[i]
            if np.sqrt(ex * ex + ey * ey) < tol:
                break
        out[k, :] = q


@cached_njit(nogil=True, error_model="numpy")
def resolved_rate_path(
    L, q, neutral, kappa, alpha, h, R, RD, first_row, sub, out_q, out_qd
):  # pragma: no cover
    """Resolved-rate inverse kinematics integrated by RK4, sampled into ``out_q``, ``out_qd``.

    ``thetadot = J^+ (rdot + kappa (r - p)) + alpha (I - J^+ J)(neutral - theta)``
    with ``J^+ = J^T (J J^T)^-1``, one classical RK4 step per row of ``R``.

    Parameters
    ----------
    L : ndarray, shape (n,)
        Segment lengths [m].
    q : ndarray, shape (n,)
        Joint angles at the start [rad] (not changed).
    neutral : ndarray, shape (n,)
        The null-space pull's goal [rad].
    kappa : float
        Gain of the correction of the endpoint's drift [1/s].
    alpha : float
        Gain of the null-space pull [1/s].
    h : float
        The step [s].
    R, RD : ndarray, shape (steps, 3, 2)
        The target [m] and its velocity [m/s] at each step's start, middle and end.
    first_row : int
        The first step sampled.
    sub : int
        Every ``sub``-th step from ``first_row`` on is sampled.
    out_q, out_qd : ndarray, shape (rows, n)
        Receive the sampled angles [rad] and rates [rad/s].
    """
    n = q.shape[0]
    q = q.copy()
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    y = np.empty(n)
    z = np.empty(n)
    s = np.empty(n)
    c = np.empty(n)
    p = np.empty(2)
    jac = np.empty((2, n))
    for step in range(R.shape[0]):
        _plan_rate(
            n, L, q, R[step, 0], RD[step, 0], neutral, kappa, alpha, 0.0, z, s, c, p, jac, k1
        )
        row = step - first_row
        if row >= 0 and row % sub == 0:
            out_q[row // sub, :] = q
            out_qd[row // sub, :] = k1
        for i in range(n):
            y[i] = q[i] + h / 2 * k1[i]
        _plan_rate(
            n, L, y, R[step, 1], RD[step, 1], neutral, kappa, alpha, 0.0, z, s, c, p, jac, k2
        )
        for i in range(n):
            y[i] = q[i] + h / 2 * k2[i]
        _plan_rate(
            n, L, y, R[step, 1], RD[step, 1], neutral, kappa, alpha, 0.0, z, s, c, p, jac, k3
        )
        for i in range(n):
            y[i] = q[i] + h * k3[i]
        _plan_rate(
            n, L, y, R[step, 2], RD[step, 2], neutral, kappa, alpha, 0.0, z, s, c, p, jac, k4
        )
        for i in range(n):
            q[i] = q[i] + h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i])
