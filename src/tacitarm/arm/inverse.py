"""Inverse kinematics of the planar chain, compiled: kinematic plans, not control.

Two plans are made outside every controller, from forward kinematics alone:

* :func:`dls_path`, the first guess of the optimal control's nodes: damped
  least squares node after node, pulled towards a posture in the Jacobian's
  null space;
* :func:`resolved_rate_path`, FEL (a)'s desired trajectory
  (:func:`tacitarm.experiments.contrasts.ik_desired`): resolved-rate inverse
  kinematics integrated with RK4.

Both were loops of small numpy operations thousands of steps long (about
0.3 s and 0.8 s of a warm ``reproduce all`` on the project's 2-core
machine); compiled, each takes about a millisecond, and compiles once, cached
on disk (the resolved rate's compile took 1.6 to 1.8 s in a cold process
there). They use the loop's endpoint and Jacobian kernel
(:func:`~tacitarm.arm.kinematics.endpoint_jacobian_kernel`) and the identity
``(I - J^+ J) z = z - J^T (J J^T)^-1 J z``; a test compares each with the
numpy formula it replaced (the resolved rate with
:func:`tacitarm.experiments.contrasts.ik_rate`). A posture where the
Jacobian loses rank (the arm straight, or folded onto itself) stops a plan
with a :class:`~tacitarm.ParameterError` that names its step.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from tacitarm import _validation as v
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
    Returns the determinant of ``J J^T + damping I`` [m^4]; ``out`` is
    meaningless where it is not > 0.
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
    return det


# called four times an RK4 step and once a least-squares step: one compiled function,
# not inlined copies (a quarter of the compile time)
@njit(nogil=True, error_model="numpy")
def _plan_rate(
    n, L, q, r, rd, neutral, kappa, alpha, damping, z, s, c, p, jac, out
):  # pragma: no cover
    """``J^+ (rd + kappa (r - p)) + alpha (I - J^+ J)(neutral - q)`` at ``q`` [rad], into ``out``.

    The resolved rate [rad/s] for the target ``r`` [m] moving at ``rd`` [m/s]
    (``damping`` 0), or with ``rd`` 0 and ``kappa`` 1 a damped least-squares
    step [rad]; ``p`` is left holding the endpoint [m] at ``q``. Returns the
    determinant of :func:`_pinv_apply`.
    """
    for i in range(n):
        z[i] = neutral[i] - q[i]
    _trig(n, q, s, c)
    endpoint_jacobian_kernel(n, L, s, c, p, jac)
    vx = rd[0] + kappa * (r[0] - p[0])
    vy = rd[1] + kappa * (r[1] - p[1])
    return _pinv_apply(n, jac, vx, vy, z, alpha, damping, out)


@cached_njit(nogil=True, error_model="numpy")
def _dls_kernel(L, targets, q_start, pull, damping, iterations, tol, out):  # pragma: no cover
    """:func:`dls_path` on checked arrays; -1, or the node where ``J J^T`` was singular."""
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
            det = _plan_rate(
                n, L, q, targets[k], still, q_start, 1.0, pull, damping, z, s, c, p, jac, step
            )
            if not det > 0.0:
                return k
            ex = targets[k, 0] - p[0]
            ey = targets[k, 1] - p[1]
            for i in range(n):
                q[i] += step[i]
            if np.sqrt(ex * ex + ey * ey) < tol:
                break
        out[k, :] = q
    return -1


@cached_njit(nogil=True, error_model="numpy")
def _rate_kernel(
    L, q, neutral, kappa, alpha, h, R, RD, first_row, sub, out_q, out_qd
):  # pragma: no cover
    """:func:`resolved_rate_path` on checked arrays; -1, or the step of a singular ``J J^T``."""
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
        d1 = _plan_rate(
            n, L, q, R[step, 0], RD[step, 0], neutral, kappa, alpha, 0.0, z, s, c, p, jac, k1
        )
        row = step - first_row
        if row >= 0 and row % sub == 0 and row // sub < out_q.shape[0]:
            out_q[row // sub, :] = q
            out_qd[row // sub, :] = k1
        for i in range(n):
            y[i] = q[i] + h / 2 * k1[i]
        d2 = _plan_rate(
            n, L, y, R[step, 1], RD[step, 1], neutral, kappa, alpha, 0.0, z, s, c, p, jac, k2
        )
        for i in range(n):
            y[i] = q[i] + h / 2 * k2[i]
        d3 = _plan_rate(
            n, L, y, R[step, 1], RD[step, 1], neutral, kappa, alpha, 0.0, z, s, c, p, jac, k3
        )
        for i in range(n):
            y[i] = q[i] + h * k3[i]
        d4 = _plan_rate(
            n, L, y, R[step, 2], RD[step, 2], neutral, kappa, alpha, 0.0, z, s, c, p, jac, k4
        )
        if not (d1 > 0.0 and d2 > 0.0 and d3 > 0.0 and d4 > 0.0):
            return step
        for i in range(n):
            q[i] = q[i] + h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i])
    return -1


def _lengths(lengths) -> np.ndarray:
    return np.array(v.vector("lengths [m]", lengths, positive=True), dtype=np.float64)


def _singular(what: str, where: str) -> v.ParameterError:
    return v.ParameterError(
        f"{what}: the endpoint Jacobian lost rank at {where} (the arm straight, or folded "
        "onto itself), where no joint motion moves the endpoint in every direction; start "
        "from another posture, or keep the target further inside the workspace"
    )


def dls_path(
    lengths,
    targets,
    q_start,
    *,
    pull: float = 0.05,
    damping: float = 1e-6,
    iterations: int = 100,
    tol: float = 1e-12,
) -> np.ndarray:
    """Damped least-squares inverse kinematics node after node: the nodes' postures [rad].

    At each node, up to ``iterations`` steps ``q += J^+ e + pull (I - J^+ J)
    (q_start - q)``, with ``e`` the endpoint's error to the node's target and
    ``J^+ = J^T (J J^T + damping I)^-1``; a node ends after the step whose
    ``|e|`` was below ``tol``. Each node starts from the last one's posture.

    Parameters
    ----------
    lengths : array_like, shape (n,)
        Segment lengths [m], > 0.
    targets : array_like, shape (N, 2)
        The nodes' endpoint targets [m].
    q_start : array_like, shape (n,)
        The first node's start and the null-space pull's goal [rad].
    pull : float
        Share of the way to ``q_start`` taken in the null space each step [-], >= 0.
    damping : float
        Added to the diagonal of ``J J^T`` [m^2], >= 0.
    iterations : int
        Steps at most per node, >= 1.
    tol : float
        Endpoint error [m] below which a node ends, >= 0.

    Returns
    -------
    ndarray, shape (N, n)

    Raises
    ------
    ParameterError
        For a malformed argument (named), or where ``J J^T + damping I`` is
        singular (naming the node).
    """
    L = _lengths(lengths)
    n = L.shape[0]
    goals = np.ascontiguousarray(v.array("targets [m]", targets, (None, 2)))
    start = np.array(v.vector("q_start [rad]", q_start, length=n), dtype=np.float64)
    out = np.empty((goals.shape[0], n))
    node = _dls_kernel(
        L,
        goals,
        start,
        v.real("pull [-]", pull, nonnegative=True),
        v.real("damping [m^2]", damping, nonnegative=True),
        v.integer("iterations", iterations, minimum=1),
        v.real("tol [m]", tol, nonnegative=True),
        out,
    )
    if node >= 0:
        raise _singular("dls_path", f"node {node} (target {goals[node].tolist()} m)")
    return out


def resolved_rate_path(
    lengths,
    q,
    neutral,
    *,
    correction: float,
    pull: float,
    h: float,
    targets,
    velocities,
    first_row: int,
    every: int,
    rows: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Resolved-rate inverse kinematics integrated by RK4, sampled: angles [rad] and rates [rad/s].

    ``thetadot = J^+ (rdot + kappa (r - p)) + alpha (I - J^+ J)(neutral - theta)``
    with ``J^+ = J^T (J J^T)^-1``, ``kappa`` the ``correction`` and ``alpha``
    the ``pull``, one classical RK4 step per row of ``targets``; every
    ``every``-th step from ``first_row`` on is sampled, ``rows`` in all.

    Parameters
    ----------
    lengths : array_like, shape (n,)
        Segment lengths [m], > 0.
    q : array_like, shape (n,)
        Joint angles at the start [rad].
    neutral : array_like, shape (n,)
        The null-space pull's goal [rad].
    correction : float
        ``kappa``, the gain of the correction of the endpoint's drift [1/s], >= 0.
    pull : float
        ``alpha``, the gain of the null-space pull [1/s], >= 0.
    h : float
        The step [s], > 0.
    targets, velocities : array_like, shape (steps, 3, 2)
        The target [m] and its velocity [m/s] at each step's start, middle and end.
    first_row : int
        The first step sampled, >= 0.
    every : int
        The steps between samples, >= 1.
    rows : int
        Samples, >= 1; the last must be a step of ``targets``.

    Returns
    -------
    q : ndarray, shape (rows, n)
    qd : ndarray, shape (rows, n)

    Raises
    ------
    ParameterError
        For a malformed argument (named), or where the Jacobian loses rank
        (naming the step and its time [s]).
    """
    L = _lengths(lengths)
    n = L.shape[0]
    start = np.array(v.vector("q [rad]", q, length=n), dtype=np.float64)
    goal = np.array(v.vector("neutral [rad]", neutral, length=n), dtype=np.float64)
    R = np.ascontiguousarray(v.array("targets [m]", targets, (None, 3, 2)))
    RD = np.ascontiguousarray(v.array("velocities [m/s]", velocities, (R.shape[0], 3, 2)))
    first = v.integer("first_row", first_row, minimum=0)
    sub = v.integer("every", every, minimum=1)
    count = v.integer("rows", rows, minimum=1)
    if first + sub * (count - 1) >= R.shape[0]:
        raise v.ParameterError(
            f"rows: {count} samples every {sub} steps from step {first} need "
            f"{first + sub * (count - 1) + 1} steps, but targets has {R.shape[0]}"
        )
    step = v.real("h [s]", h, positive=True)
    out_q, out_qd = np.empty((count, n)), np.empty((count, n))
    at = _rate_kernel(
        L,
        start,
        goal,
        v.real("correction [1/s]", correction, nonnegative=True),
        v.real("pull [1/s]", pull, nonnegative=True),
        step,
        R,
        RD,
        first,
        sub,
        out_q,
        out_qd,
    )
    if at >= 0:
        raise _singular("resolved_rate_path", f"step {at} (t = {at * step:.6g} s)")
    return out_q, out_qd
