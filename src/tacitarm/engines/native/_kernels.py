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

from numba import njit

from tacitarm._jit import cached_njit
from tacitarm.arm.kinematics import trig_kernel
from tacitarm.kernel import fma

SEMI_IMPLICIT_EULER = 0
RK4 = 1


@njit(nogil=True, error_model="numpy", inline="always")
def solve_small(n, work, R, qdd):  # pragma: no cover - compiled
    """Solve ``M y = rhs`` for n = 2 or 3 by the adjugate; write the joint accelerations.

    ``M`` is the symmetric positive-definite matrix in the lower triangle of
    ``work[:n, :n]``, ``rhs`` is ``work[R]``; ``y`` are the absolute
    accelerations [rad/s^2] and ``qdd[i] = y[i] - y[i - 1]``. ``M`` is a mass
    matrix (condition numbers of tens to thousands), where Cramer's rule is as
    accurate as LDL^T to a few ulp; tests compare it with LDL^T and with
    closed-form dynamics.
    """
    r0 = work[R, 0]
    r1 = work[R, 1]
    m00 = work[0, 0]
    m10 = work[1, 0]
    m11 = work[1, 1]
    if n == 2:
        inv = 1.0 / fma(m00, m11, -(m10 * m10))
        y0 = fma(m11, r0, -(m10 * r1)) * inv
        y1 = fma(m00, r1, -(m10 * r0)) * inv
        qdd[0] = y0
        qdd[1] = y1 - y0
        return
    r2 = work[R, 2]
    m20 = work[2, 0]
    m21 = work[2, 1]
    m22 = work[2, 2]
    c00 = fma(m11, m22, -(m21 * m21))
    c01 = fma(m20, m21, -(m10 * m22))
    c02 = fma(m10, m21, -(m11 * m20))
    c11 = fma(m00, m22, -(m20 * m20))
    c12 = fma(m10, m20, -(m00 * m21))
    c22 = fma(m00, m11, -(m10 * m10))
    inv = 1.0 / fma(m00, c00, fma(m10, c01, m20 * c02))
    y0 = fma(c00, r0, fma(c01, r1, c02 * r2)) * inv
    y1 = fma(c01, r0, fma(c11, r1, c12 * r2)) * inv
    y2 = fma(c02, r0, fma(c12, r1, c22 * r2)) * inv
    qdd[0] = y0
    qdd[1] = y1 - y0
    qdd[2] = y2 - y1


@njit(nogil=True, error_model="numpy", inline="always")
def accel_kernel(n, H, G, inertia, gravity, Ja, bd, s, c, qd, tau, work, qdd):  # pragma: no cover
    """Joint accelerations ``qdd`` [rad/s^2] for sin/cos ``s, c`` of the absolute angles.

    ``work`` is scratch of shape ``(n + 3, n)``: rows ``0..n-1`` hold the
    matrix and its factor, row ``n`` the right-hand side, row ``n + 1`` the
    absolute velocities and row ``n + 2`` the velocity-product terms, then the
    reciprocal pivots. For n = 2 and 3 the system is solved in closed form
    (:func:`solve_small`), beyond by an LDL^T factorisation with one division
    per pivot.
    """
    R = n
    W = n + 1
    D = n + 2
    acc = 0.0
    for a in range(n):
        acc += qd[a]
        work[W, a] = acc
        work[D, a] = 0.0
    # each pair a > b once: sin(phi_a - phi_b) enters the velocity-product terms of
    # both (with opposite signs; H is symmetric) and cos(phi_a - phi_b) the mass matrix
    for a in range(n):
        sa = s[a]
        ca = c[a]
        wa = work[W, a]
        for b in range(a):
            hs = H[a, b] * fma(sa, c[b], -(ca * s[b]))
            wb = work[W, b]
            work[D, a] = fma(hs, wb * wb, work[D, a])
            work[D, b] = fma(-hs, wa * wa, work[D, b])
            work[a, b] = fma(H[a, b], fma(ca, c[b], sa * s[b]), Ja[a, b])
        work[a, a] = H[a, a] + inertia[a] + Ja[a, a]  # cos(phi_a - phi_a) = 1 exactly
    for a in range(n):
        # generalised force minus the velocity-product and gravity terms
        qa = fma(-bd[a], qd[a], tau[a])
        if a + 1 < n:
            qa -= fma(-bd[a + 1], qd[a + 1], tau[a + 1])
        work[R, a] = fma(-(gravity * G[a]), s[a], qa - work[D, a])
    if n == 2 or n == 3:
        # closed form (the adjugate over the determinant): one division and a short
        # chain of dependent operations, where LDL^T chains a division per pivot
        # (n is a constant of the generated loop, so this branch is resolved
        # when it is compiled)
        solve_small(n, work, R, qdd)
        return
    # LDL^T in place: strict lower triangle holds L, work[D] holds 1 / D
    for j in range(n):
        d = work[j, j]
        for k in range(j):
            d = fma(-(work[j, k] * work[j, k]), work[D, k], d)
        inv = 1.0 / d
        work[D, j] = inv
        for i in range(j + 1, n):
            x = work[i, j]
            for k in range(j):
                x = fma(-(work[i, k] * work[j, k]), work[D, k], x)
            work[i, j] = x
    # here work[i, j] (i > j) holds L_ij * D_j; solve L D L^T y = rhs
    for i in range(n):
        x = work[R, i]
        for k in range(i):
            x = fma(-(work[i, k] * work[D, k]), work[R, k], x)
        work[R, i] = x
    for i in range(n - 1, -1, -1):
        x = work[R, i] * work[D, i]
        for k in range(i + 1, n):
            x = fma(-(work[k, i] * work[D, i]), work[R, k], x)
        work[R, i] = x
    prev = 0.0
    for i in range(n):
        qdd[i] = work[R, i] - prev
        prev = work[R, i]


def _integrators(accel):
    """Both integrators' steps, written once over the acceleration kernel ``accel``.

    Returns ``(euler, rk4, step)``: the semi-implicit Euler and the RK4 step
    and ``step``, which picks one by its ``integrator`` argument. The loops
    inline one of the first two with :func:`accel_kernel` inlined in turn (the
    branches of the loop's constant ``n`` resolved); :func:`python_path_step`
    calls ``step`` with ``accel`` a compiled function of its own, compiled
    once, which numba builds several times faster than an inlined copy per
    evaluation of every branch (the arithmetic, and so the bits, are the same:
    a test compares the two paths).

    Each takes ``(n, H, G, inertia, gravity, Ja, bd, dt, q, qd, tau, s, c,
    scratch, work)`` (``step`` the integrator's code after ``bd``) and
    advances ``q`` [rad], ``qd`` [rad/s] by one step ``dt`` [s] under the
    constant ``tau`` [N m]. ``s`` and ``c`` must hold sin/cos of the absolute
    angles of the current ``q`` on entry; on exit they are stale. ``scratch``
    has ``(1, n)`` rows for Euler and ``(9, n)`` for RK4; ``work`` is the
    acceleration's scratch, ``(n + 3, n)``.
    """

    def euler(n, H, G, inertia, gravity, Ja, bd, dt, q, qd, tau, s, c, scratch, work):
        """Semi-implicit Euler: the velocity first, the position with the new velocity."""
        a = scratch[0]  # pragma: no cover - compiled
        accel(n, H, G, inertia, gravity, Ja, bd, s, c, qd, tau, work, a)
        for i in range(n):
            qd[i] = fma(dt, a[i], qd[i])
            q[i] = fma(dt, qd[i], q[i])

    def rk4(n, H, G, inertia, gravity, Ja, bd, dt, q, qd, tau, s, c, scratch, work):
        """Classical fourth-order Runge-Kutta with the torque held over the step."""
        # The four evaluations are one loop over the stages, so the acceleration is
        # written (and inlined) once: four inlined copies made the RK4 loop's compile
        # 37.5 s against 10.7 s (measured on a 2-core machine; the same bits and the same
        # time a step). Rows of scratch: the stages' accelerations K[0..3] (rows 0-3),
        # their positions (row 4) and velocities V[1..3] (rows 5-7), V[0] = qd (row 8,
        # then the sum of the accelerations); the operations of the written-out stages,
        # in their order.
        h = 0.5 * dt
        qs = scratch[4]
        v0 = scratch[8]
        for i in range(n):
            v0[i] = qd[i]
        for st in range(4):
            vel = v0 if st == 0 else scratch[4 + st]
            if st > 0:
                w = dt if st == 3 else h
                prev_v = v0 if st == 1 else scratch[3 + st]
                prev_k = scratch[st - 1]
                for i in range(n):
                    qs[i] = fma(w, prev_v[i], q[i])
                    vel[i] = fma(w, prev_k[i], qd[i])
                trig_kernel(n, qs, s, c)
            accel(n, H, G, inertia, gravity, Ja, bd, s, c, vel, tau, work, scratch[st])
        k1v = scratch[0]
        k2v = scratch[1]
        k3v = scratch[2]
        k4v = scratch[3]
        vs2 = scratch[5]
        vs3 = scratch[6]
        vs4 = scratch[7]
        a = scratch[8]
        sixth = dt / 6.0
        for i in range(n):
            q[i] = fma(sixth, fma(2.0, vs2[i] + vs3[i], qd[i] + vs4[i]), q[i])
            a[i] = fma(2.0, k2v[i] + k3v[i], k1v[i] + k4v[i])
            qd[i] = fma(sixth, a[i], qd[i])

    opts = {"nogil": True, "error_model": "numpy", "inline": "always"}
    euler_kernel, rk4_kernel = njit(**opts)(euler), njit(**opts)(rk4)

    def step(n, H, G, inertia, gravity, Ja, bd, integrator, dt, q, qd, tau, s, c, scratch, work):
        """One step of the integrator ``integrator`` (its code)."""
        if integrator == SEMI_IMPLICIT_EULER:  # pragma: no cover - compiled
            euler_kernel(n, H, G, inertia, gravity, Ja, bd, dt, q, qd, tau, s, c, scratch, work)
        else:
            rk4_kernel(n, H, G, inertia, gravity, Ja, bd, dt, q, qd, tau, s, c, scratch, work)

    return euler_kernel, rk4_kernel, njit(**opts)(step)


euler_kernel, rk4_kernel, step_kernel = _integrators(accel_kernel)


# --- the engine kernels of the contract (tacitarm.kernel) ---------------------------------
# ``params = (H, G, inertia, gravity, armature, damping)``; scratch of scratch_rows(n) rows.


def scratch_rows(integrator: int, n: int) -> int:
    """Rows of engine scratch for ``integrator`` and ``n`` joints."""
    return (1 if integrator == SEMI_IMPLICIT_EULER else 9) + n + 3


@njit(nogil=True, error_model="numpy", inline="always")
def native_euler_step(n, dt, q, qd, tau, s, c, params, scratch):
    """Semi-implicit Euler step of the native engine (engine signature of the contract)."""
    H, G, inertia, gravity, Ja, bd = params
    euler_kernel(n, H, G, inertia, gravity, Ja, bd, dt, q, qd, tau, s, c, scratch[:1], scratch[1:])


@njit(nogil=True, error_model="numpy", inline="always")
def native_rk4_step(n, dt, q, qd, tau, s, c, params, scratch):
    """Classical RK4 step of the native engine (engine signature of the contract)."""
    H, G, inertia, gravity, Ja, bd = params
    rk4_kernel(n, H, G, inertia, gravity, Ja, bd, dt, q, qd, tau, s, c, scratch[:9], scratch[9:])


def _plain(fn):
    """The Python function of a compiled one (itself where NUMBA_DISABLE_JIT is set)."""
    return getattr(fn, "py_func", fn)


_called_accel = njit(nogil=True, error_model="numpy")(_plain(accel_kernel))
_called_step = njit(nogil=True, error_model="numpy")(_plain(_integrators(_called_accel)[2]))


@cached_njit(nogil=True, error_model="numpy")
def python_path_step(n, H, G, inertia, gravity, Ja, bd, code, dt, q, qd, tau, s, c, scratch, work):
    """One step for the plain-Python loop (:meth:`NativeEngine.step`): sines, cosines, step.

    ``n`` and the integrator are arguments, so one compile serves every arm
    and both integrators; the acceleration is a call, not inlined (see
    :func:`_integrators`). Compiled once and cached on disk, keyed on every
    source it depends on (:func:`tacitarm._jit.cached_njit`), so that a
    controller without a kernel does not wait for a compile in every new
    process, and an edit to a kernel it calls is never run stale.
    """  # pragma: no cover - compiled
    trig_kernel(n, q, s, c)
    _called_step(n, H, G, inertia, gravity, Ja, bd, code, dt, q, qd, tau, s, c, scratch, work)
