"""The rigid-body model of the planar chain, as vectorised numpy functions.

This is the one numpy statement of the plant's equations of motion

    M(q) qdd + h(q, qd) + g(q) + B qd = tau,

with ``M`` the mass matrix (joint armature included), ``h`` the Coriolis and
centrifugal (velocity-product) torques, ``g`` the torque that gravity needs
resisting and ``B = diag(damping)`` the joints' viscous friction. The
analysis (:mod:`tacitarm.analysis.torques`), the simulation loop's step check,
the model-based tools (:mod:`tacitarm.optimal`) and the tests use it; the
engines take their constants from :func:`lumped`; the compiled kernel
(:mod:`tacitarm.engines.native._kernels`) and the CasADi expressions
(:mod:`tacitarm.optimal.casadi_dynamics`) are the same equations, checked
against these functions by ``tests/test_model_parity.py``. Controllers never
import this module.

Derivation
----------
In absolute segment angles ``phi = T q`` (``T`` lower-triangular ones; the
convention of :mod:`tacitarm.arm.model`) and with ``r[k, a]`` the lever of
segment ``a`` in the position of body ``k`` (``L_a`` for ``a < k``, ``c_k``
for ``a = k``, zero beyond; a load at the tip is one more body with
``r = L_a``), the kinetic energy is
``1/2 sum_ab (H_ab cos(phi_a - phi_b) + I_a delta_ab + A_ab) phid_a phid_b``
and the potential energy ``-g sum_a G_a cos(phi_a)``, with the constants of
:class:`LumpedParams`. Joint torques enter in absolute angles as
``Q = T^-T tau``, so ``M = T^T M_abs T`` and every torque is ``T^T`` of its
absolute counterpart: ``(T^T x)_i = sum_{a >= i} x_a``.

Shapes
------
Every function takes one state, ``q`` [rad] and ``qd`` [rad/s] of shape
``(n,)``, or a batch of shape ``(..., n)`` (arguments broadcast against one
another), and returns one result per state, without a Python loop over the
states.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from tacitarm import _validation as v
from tacitarm.arm.model import ArmParams

__all__ = [
    "LumpedParams",
    "bias_torque",
    "damping_torque",
    "forward_dynamics",
    "gravity_torque",
    "inverse_dynamics",
    "lumped",
    "mass_matrix",
    "mechanical_energy",
]


@dataclass(frozen=True)
class LumpedParams:
    """Constants of the chain in absolute angles (see the module docstring).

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
    """Return the lumped constants of ``arm`` (cached per arm; the arrays are read-only).

    Parameters
    ----------
    arm : ArmParams
        The plant.

    Returns
    -------
    LumpedParams
    """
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
    inertia = arm.inertias
    inertia[n - 1] += arm.load_inertia
    D = np.eye(n) - np.eye(n, k=-1)
    armature = D.T @ np.diag(np.array(arm.armature)) @ D
    damping = np.array(arm.damping)
    for arr in (H, G, inertia, armature, damping):
        arr.setflags(write=False)
    return LumpedParams(H, G, inertia, arm.gravity, armature, damping)


# --- helpers ------------------------------------------------------------------------------
def _state(arm: ArmParams, name: str, x) -> np.ndarray:
    """``x`` as a float array whose last axis has one entry per joint."""
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] != arm.n_joints:
        raise v.ParameterError(
            f"{name} must have shape (n,) or (..., n) with n = {arm.n_joints} joints, "
            f"got shape {arr.shape}"
        )
    return arr


def _tail_sum(x: np.ndarray, axis: int) -> np.ndarray:
    """``sum_{a >= i} x_a`` along ``axis``: ``T^T x`` for the lower-triangular ones ``T``."""
    return np.flip(np.cumsum(np.flip(x, axis), axis=axis), axis)


def _differences(phi: np.ndarray) -> np.ndarray:
    """``phi_a - phi_b``, shape ``(..., n, n)``."""
    return phi[..., :, None] - phi[..., None, :]


# --- the model ----------------------------------------------------------------------------
def mass_matrix(arm: ArmParams, q) -> np.ndarray:
    """Joint-space mass matrix ``M(q)`` [kg m^2], armature included.

    Parameters
    ----------
    arm : ArmParams
        The plant.
    q : array_like, shape (n,) or (..., n)
        Joint angles [rad].

    Returns
    -------
    ndarray, shape (n, n) or (..., n, n)
        Symmetric positive definite.
    """
    lp = lumped(arm)
    phi = np.cumsum(_state(arm, "q [rad]", q), axis=-1)
    mabs = lp.H * np.cos(_differences(phi)) + np.diag(lp.inertia) + lp.armature
    return _tail_sum(_tail_sum(mabs, -1), -2)


def bias_torque(arm: ArmParams, q, qd) -> np.ndarray:
    """Coriolis and centrifugal joint torques ``h(q, qd) = C(q, qd) qd`` [N m].

    Parameters
    ----------
    arm : ArmParams
        The plant.
    q : array_like, shape (n,) or (..., n)
        Joint angles [rad].
    qd : array_like, shape (n,) or (..., n)
        Joint velocities [rad/s].

    Returns
    -------
    ndarray, shape (n,) or (..., n)
    """
    lp = lumped(arm)
    phi = np.cumsum(_state(arm, "q [rad]", q), axis=-1)
    w2 = np.cumsum(_state(arm, "qd [rad/s]", qd), axis=-1) ** 2
    cabs = np.einsum("...ab,...b->...a", lp.H * np.sin(_differences(phi)), w2)
    return _tail_sum(cabs, -1)


def gravity_torque(arm: ArmParams, q) -> np.ndarray:
    """Gravity joint torques ``g(q)`` [N m] (the torque gravity needs resisting).

    Parameters
    ----------
    arm : ArmParams
        The plant.
    q : array_like, shape (n,) or (..., n)
        Joint angles [rad].

    Returns
    -------
    ndarray, shape (n,) or (..., n)
    """
    lp = lumped(arm)
    phi = np.cumsum(_state(arm, "q [rad]", q), axis=-1)
    return _tail_sum(lp.gravity * lp.G * np.sin(phi), -1)


def damping_torque(arm: ArmParams, qd) -> np.ndarray:
    """Joint viscous friction torques ``b_i qd_i`` [N m] (the torque resisting motion).

    Parameters
    ----------
    arm : ArmParams
        The plant.
    qd : array_like, shape (n,) or (..., n)
        Joint velocities [rad/s].

    Returns
    -------
    ndarray, shape (n,) or (..., n)
    """
    return lumped(arm).damping * _state(arm, "qd [rad/s]", qd)


def inverse_dynamics(arm: ArmParams, q, qd, qdd) -> np.ndarray:
    """Joint torques [N m] that produce the accelerations ``qdd``.

    Parameters
    ----------
    arm : ArmParams
        The plant.
    q : array_like, shape (n,) or (..., n)
        Joint angles [rad].
    qd : array_like, shape (n,) or (..., n)
        Joint velocities [rad/s].
    qdd : array_like, shape (n,) or (..., n)
        Joint accelerations [rad/s^2].

    Returns
    -------
    ndarray, shape (n,) or (..., n)
        ``M(q) qdd + h(q, qd) + g(q) + B qd``.
    """
    qdd = _state(arm, "qdd [rad/s^2]", qdd)
    return (
        np.einsum("...ij,...j->...i", mass_matrix(arm, q), qdd)
        + bias_torque(arm, q, qd)
        + gravity_torque(arm, q)
        + damping_torque(arm, qd)
    )


def forward_dynamics(arm: ArmParams, q, qd, tau) -> np.ndarray:
    """Joint accelerations [rad/s^2] under the joint torques ``tau``.

    Parameters
    ----------
    arm : ArmParams
        The plant.
    q : array_like, shape (n,) or (..., n)
        Joint angles [rad].
    qd : array_like, shape (n,) or (..., n)
        Joint velocities [rad/s].
    tau : array_like, shape (n,) or (..., n)
        Joint torques [N m].

    Returns
    -------
    ndarray, shape (n,) or (..., n)
        ``M(q)^-1 (tau - h(q, qd) - g(q) - B qd)``.
    """
    rhs = (
        _state(arm, "tau [N m]", tau)
        - bias_torque(arm, q, qd)
        - gravity_torque(arm, q)
        - damping_torque(arm, qd)
    )
    M = mass_matrix(arm, q)
    n = arm.n_joints
    batch = np.broadcast_shapes(M.shape[:-2], rhs.shape[:-1])
    M = np.broadcast_to(M, (*batch, n, n))
    rhs = np.broadcast_to(rhs, (*batch, n))
    return np.linalg.solve(M, rhs[..., None])[..., 0]


def mechanical_energy(arm: ArmParams, q, qd) -> float | np.ndarray:
    """Kinetic plus potential energy [J], the potential zero with every body at the base height.

    Parameters
    ----------
    arm : ArmParams
        The plant.
    q : array_like, shape (n,) or (..., n)
        Joint angles [rad].
    qd : array_like, shape (n,) or (..., n)
        Joint velocities [rad/s].

    Returns
    -------
    float or ndarray, shape (...)
        A float for one state, an array for a batch.
    """
    lp = lumped(arm)
    qd = _state(arm, "qd [rad/s]", qd)
    phi = np.cumsum(_state(arm, "q [rad]", q), axis=-1)
    kinetic = 0.5 * np.einsum("...i,...ij,...j->...", qd, mass_matrix(arm, q), qd)
    energy = kinetic - lp.gravity * (np.cos(phi) @ lp.G)
    return float(energy) if np.ndim(energy) == 0 else energy
