"""The dynamics model of the planar chain, as plain numpy functions.

These are the model-based quantities (mass matrix, Coriolis/centrifugal and
gravity torques) of :mod:`tacitarm.engines.native._kernels`, written out for
tests, for analysis and for the model-based tools that are allowed to know
the plant. Controllers never import this module.

All functions take joint angles ``q`` [rad] and velocities ``qd`` [rad/s] in
the convention of :mod:`tacitarm.arm.model`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from tacitarm.arm.model import ArmParams

__all__ = [
    "LumpedParams",
    "bias_torque",
    "forward_dynamics",
    "gravity_torque",
    "inverse_dynamics",
    "lumped",
    "mass_matrix",
    "mechanical_energy",
]


@dataclass(frozen=True)
class LumpedParams:
    """Constants of the chain in absolute angles (see the module docstring of ``_kernels``).

    Attributes
    ----------
    H : ndarray, shape (n, n)
        ``H_ab = sum_k m_k r[k, a] r[k, b]`` [kg m^2].
    G : ndarray, shape (n,)
        ``G_a = sum_k m_k r[k, a]`` [kg m].
    inertia : ndarray, shape (n,)
        Inertias about the centres of mass [kg m^2] (the last one with the
        load's own inertia).
    gravity : float
        [m/s^2].
    armature : ndarray, shape (n, n)
        The joints' rotor inertias in absolute angles, ``D^T diag(a) D`` with
        ``D`` the difference matrix (``thetadot = D phidot``) [kg m^2].
    damping : ndarray, shape (n,)
        Joint viscous friction [N m s/rad].
    """

    H: np.ndarray
    G: np.ndarray
    inertia: np.ndarray
    gravity: float
    armature: np.ndarray
    damping: np.ndarray


@functools.lru_cache(maxsize=256)
def lumped(arm: ArmParams) -> LumpedParams:
    """Return the lumped constants of ``arm``."""
    n = arm.n_joints
    L, m, c = arm.lengths, arm.masses, arm.coms
    bodies = n + (1 if arm.load_mass > 0.0 else 0)
    r = np.zeros((bodies, n))
    mass = np.zeros(bodies)
    for k in range(n):
        r[k, :k] = L[:k]
        r[k, k] = c[k]
        mass[k] = m[k]
    if bodies > n:
        r[n, :] = L
        mass[n] = arm.load_mass
    H = np.einsum("k,ka,kb->ab", mass, r, r)
    G = mass @ r
    for arr in (H, G):
        arr.setflags(write=False)
    inertia = arm.inertias
    inertia[n - 1] += arm.load_inertia
    D = np.eye(n) - np.eye(n, k=-1)
    armature = D.T @ np.diag(np.array(arm.armature)) @ D
    damping = np.array(arm.damping)
    for arr in (inertia, armature, damping):
        arr.setflags(write=False)
    return LumpedParams(H, G, inertia, arm.gravity, armature, damping)


def _trig(q):
    phi = np.cumsum(np.asarray(q, dtype=float))
    return phi, np.sin(phi), np.cos(phi)


def _T(n):
    return np.tril(np.ones((n, n)))


def mass_matrix(arm: ArmParams, q) -> np.ndarray:
    """Joint-space mass matrix ``M(q)`` [kg m^2], shape ``(n, n)``."""
    lp = lumped(arm)
    phi, _, _ = _trig(q)
    Mabs = lp.H * np.cos(phi[:, None] - phi[None, :]) + np.diag(lp.inertia) + lp.armature
    T = _T(arm.n_joints)
    return T.T @ Mabs @ T


def bias_torque(arm: ArmParams, q, qd) -> np.ndarray:
    """Coriolis and centrifugal joint torques ``C(q, qd) qd`` [N m]."""
    lp = lumped(arm)
    phi, _, _ = _trig(q)
    w = np.cumsum(np.asarray(qd, dtype=float))
    cabs = (lp.H * np.sin(phi[:, None] - phi[None, :])) @ (w**2)
    return _T(arm.n_joints).T @ cabs


def gravity_torque(arm: ArmParams, q) -> np.ndarray:
    """Gravity joint torques ``g(q)`` [N m] (the torque gravity needs resisting)."""
    lp = lumped(arm)
    _, s, _ = _trig(q)
    return _T(arm.n_joints).T @ (lp.gravity * lp.G * s)


def damping_torque(arm: ArmParams, qd) -> np.ndarray:
    """Joint viscous friction torques ``b_i thetadot_i`` [N m] (the torque resisting motion)."""
    return np.array(arm.damping) * np.asarray(qd, dtype=float)


def inverse_dynamics(arm: ArmParams, q, qd, qdd) -> np.ndarray:
    """Joint torques [N m] that produce accelerations ``qdd`` [rad/s^2]."""
    return (
        mass_matrix(arm, q) @ np.asarray(qdd, dtype=float)
        + bias_torque(arm, q, qd)
        + gravity_torque(arm, q)
        + damping_torque(arm, qd)
    )


def forward_dynamics(arm: ArmParams, q, qd, tau) -> np.ndarray:
    """Joint accelerations [rad/s^2] under joint torques ``tau`` [N m]."""
    rhs = (
        np.asarray(tau, dtype=float)
        - bias_torque(arm, q, qd)
        - gravity_torque(arm, q)
        - damping_torque(arm, qd)
    )
    return np.linalg.solve(mass_matrix(arm, q), rhs)


def mechanical_energy(arm: ArmParams, q, qd) -> float:
    """Kinetic plus potential energy [J], potential zero with every body at the base height."""
    lp = lumped(arm)
    _, _, c = _trig(q)
    qd = np.asarray(qd, dtype=float)
    kinetic = 0.5 * qd @ mass_matrix(arm, q) @ qd
    return float(kinetic - lp.gravity * lp.G @ c)
