"""Compiled rigid-body dynamics of the planar chain (numba, allocation-free).

The chain is written in absolute segment angles ``phi = T theta`` (``T``
lower-triangular ones). With ``r[k, a]`` the lever of segment ``a`` in the
position of body ``k`` (``L_a`` for ``a < k``, ``c_k`` for ``a = k``, zero
beyond; the endpoint load is one more body with ``r = L_a``), the kinetic
energy is ``1/2 sum_ab H_ab cos(phi_a - phi_b) phid_a phid_b + 1/2 sum_a I_a phid_a^2``
with the constants ``H_ab = sum_k m_k r[k, a] r[k, b]``, and the potential is
``-g sum_a G_a cos(phi_a)`` with ``G_a = sum_k m_k r[k, a]``. Lagrange's
equations in absolute angles are

    sum_b (H_ab cos(phi_a - phi_b) + I_a delta_ab) phidd_b
        + sum_b H_ab sin(phi_a - phi_b) phid_b^2 + g G_a sin(phi_a) = Q_a,

where the generalised force of joint torques ``tau`` is
``Q_a = tau_a - tau_{a+1}``. The joint accelerations are then
``thetadd_0 = phidd_0`` and ``thetadd_i = phidd_i - phidd_{i-1}``. The
symmetric positive-definite system is solved by an in-place Cholesky
factorisation. This is exact for any number of links.
"""

from __future__ import annotations

import math

from numba import njit

from tacitarm.arm.kinematics import trig_kernel

SEMI_IMPLICIT_EULER = 0
RK4 = 1


@njit(cache=True, nogil=True)
def accel_kernel(H, G, inertia, gravity, s, c, qd, tau, work, qdd):  # pragma: no cover
    """Joint accelerations ``qdd`` [rad/s^2] for sin/cos ``s, c`` of the absolute angles.

    ``work`` is scratch of shape ``(n + 2, n)``: rows ``0..n-1`` hold the
    matrix, row ``n`` the right-hand side and row ``n + 1`` the absolute velocities.
    """
    n = qd.shape[0]
    w = work[n + 1]
    rhs = work[n]
    acc = 0.0
    for a in range(n):
        acc += qd[a]
        w[a] = acc
    for a in range(n):
        # generalised force, velocity-product and gravity terms
        qa = tau[a] - (tau[a + 1] if a + 1 < n else 0.0)
        cor = 0.0
        for b in range(n):
            if b != a:
                cor += H[a, b] * (s[a] * c[b] - c[a] * s[b]) * w[b] * w[b]
        rhs[a] = qa - cor - gravity * G[a] * s[a]
        for b in range(a + 1):
            m = H[a, b] * (c[a] * c[b] + s[a] * s[b])
            if a == b:
                m += inertia[a]
            work[a, b] = m
    # Cholesky, lower triangle in place
    for j in range(n):
        d = work[j, j]
        for k in range(j):
            d -= work[j, k] * work[j, k]
        d = math.sqrt(d)
        work[j, j] = d
        for i in range(j + 1, n):
            x = work[i, j]
            for k in range(j):
                x -= work[i, k] * work[j, k]
            work[i, j] = x / d
    for i in range(n):
        x = rhs[i]
        for k in range(i):
            x -= work[i, k] * rhs[k]
        rhs[i] = x / work[i, i]
    for i in range(n - 1, -1, -1):
        x = rhs[i]
        for k in range(i + 1, n):
            x -= work[k, i] * rhs[k]
        rhs[i] = x / work[i, i]
    prev = 0.0
    for i in range(n):
        qdd[i] = rhs[i] - prev
        prev = rhs[i]


@njit(cache=True, nogil=True)
def step_kernel(H, G, inertia, gravity, integrator, dt, q, qd, tau, s, c, scratch, work):
    """Advance ``q`` [rad], ``qd`` [rad/s] by one step ``dt`` [s] under constant ``tau`` [N m].

    ``s`` and ``c`` must hold sin/cos of the absolute angles of the current ``q``
    on entry; on exit they are stale. ``scratch`` has shape ``(9, n)``.
    """  # pragma: no cover
    n = q.shape[0]
    if integrator == SEMI_IMPLICIT_EULER:
        a = scratch[0]
        accel_kernel(H, G, inertia, gravity, s, c, qd, tau, work, a)
        for i in range(n):
            qd[i] += dt * a[i]
            q[i] += dt * qd[i]
        return
    # classical RK4 with the torque held over the step
    k1v = scratch[0]
    k2v = scratch[1]
    k3v = scratch[2]
    k4v = scratch[3]
    qs = scratch[4]
    vs2 = scratch[5]
    vs3 = scratch[6]
    vs4 = scratch[7]
    a = scratch[8]
    h = 0.5 * dt
    accel_kernel(H, G, inertia, gravity, s, c, qd, tau, work, k1v)
    for i in range(n):
        qs[i] = q[i] + h * qd[i]
        vs2[i] = qd[i] + h * k1v[i]
    trig_kernel(qs, s, c)
    accel_kernel(H, G, inertia, gravity, s, c, vs2, tau, work, k2v)
    for i in range(n):
        qs[i] = q[i] + h * vs2[i]
        vs3[i] = qd[i] + h * k2v[i]
    trig_kernel(qs, s, c)
    accel_kernel(H, G, inertia, gravity, s, c, vs3, tau, work, k3v)
    for i in range(n):
        qs[i] = q[i] + dt * vs3[i]
        vs4[i] = qd[i] + dt * k3v[i]
    trig_kernel(qs, s, c)
    accel_kernel(H, G, inertia, gravity, s, c, vs4, tau, work, k4v)
    sixth = dt / 6.0
    for i in range(n):
        q[i] += sixth * (qd[i] + 2.0 * vs2[i] + 2.0 * vs3[i] + vs4[i])
        a[i] = k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]
        qd[i] += sixth * a[i]
