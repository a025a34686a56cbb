"""The chain's dynamics and kinematics as CasADi expressions (same equations as the engine)."""

from __future__ import annotations

import casadi as ca

from tacitarm.arm.model import ArmParams
from tacitarm.engines.native.dynamics import lumped

__all__ = ["endpoint_function", "inverse_dynamics_function"]


def _absolute(q):
    n = q.shape[0]
    phi = [q[0]]
    for i in range(1, n):
        phi.append(phi[-1] + q[i])
    return phi


def inverse_dynamics_function(arm: ArmParams) -> ca.Function:
    """``tau = ID(q, qd, qdd)`` [N m] as a CasADi function of column vectors."""
    n = arm.n_joints
    lp = lumped(arm)
    q, qd, qdd = ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n)
    phi = _absolute(q)
    w = [qd[0]]
    a = [qdd[0]]
    for i in range(1, n):
        w.append(w[-1] + qd[i])
        a.append(a[-1] + qdd[i])
    # generalised forces in absolute angles, then joint torques tau_i = sum_{a >= i} Q_a
    Q = []
    for i in range(n):
        qi = lp.inertia[i] * a[i] + lp.gravity * lp.G[i] * ca.sin(phi[i])
        for b in range(n):
            qi += lp.H[i, b] * (
                ca.cos(phi[i] - phi[b]) * a[b] + ca.sin(phi[i] - phi[b]) * w[b] ** 2
            )
        Q.append(qi)
    tau = [None] * n
    acc = 0
    for i in range(n - 1, -1, -1):
        acc = acc + Q[i]
        tau[i] = acc
    # joint armature (rotor inertia on the joint acceleration) and viscous friction
    for i in range(n):
        tau[i] = tau[i] + arm.armature[i] * qdd[i] + arm.damping[i] * qd[i]
    return ca.Function("inverse_dynamics", [q, qd, qdd], [ca.vertcat(*tau)])


def endpoint_function(arm: ArmParams) -> ca.Function:
    """Endpoint position [m] of joint angles ``q`` [rad] as a CasADi function."""
    n = arm.n_joints
    q = ca.SX.sym("q", n)
    phi = _absolute(q)
    x = sum(arm.lengths[i] * ca.sin(phi[i]) for i in range(n))
    y = sum(-arm.lengths[i] * ca.cos(phi[i]) for i in range(n))
    return ca.Function("endpoint", [q], [ca.vertcat(x, y)])
