"""Forward kinematics and the endpoint Jacobian of the planar chain.

Only segment lengths enter here: this is the knowledge the paper grants the
controller ("only forward kinematics information is available").

Angles follow :mod:`tacitarm.arm.model`: ``theta[0]`` from the downward
vertical, the rest relative, counterclockwise positive, so that the
absolute angle of segment ``i`` is ``phi[i] = sum(theta[:i+1])`` and
segment ``i`` points along ``(sin phi[i], -cos phi[i])``.

The ``*_kernel`` functions are the allocation-free numba versions used on
the compiled simulation path; the plain functions are vectorised numpy.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["endpoint", "jacobian", "joint_positions", "joint_velocities_to_endpoint"]


def _absolute(q: np.ndarray) -> np.ndarray:
    return np.cumsum(np.asarray(q, dtype=float), axis=-1)


def joint_positions(lengths: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Positions of the base, every joint and the endpoint.

    Parameters
    ----------
    lengths : array_like, shape (n,)
        Segment lengths [m].
    q : array_like, shape (..., n)
        Joint angles [rad].

    Returns
    -------
    ndarray, shape (..., n + 1, 2)
        Row 0 is the base (origin), row ``i`` the distal end of segment ``i-1``,
        the last row the endpoint [m].
    """
    lengths = np.asarray(lengths, dtype=float)
    phi = _absolute(q)
    seg = np.stack([lengths * np.sin(phi), -lengths * np.cos(phi)], axis=-1)
    zero = np.zeros((*seg.shape[:-2], 1, 2))
    return np.concatenate([zero, np.cumsum(seg, axis=-2)], axis=-2)


def endpoint(lengths: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Endpoint position [m], shape ``(..., 2)``, for joint angles ``q`` [rad]."""
    return joint_positions(lengths, q)[..., -1, :]


def jacobian(lengths: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Endpoint Jacobian ``d p / d theta`` [m/rad], shape ``(..., 2, n)``.

    Column ``i`` is the endpoint velocity per unit velocity of joint ``i``:
    ``J[:, i] = sum_{l >= i} L_l (cos phi_l, sin phi_l)``.
    """
    lengths = np.asarray(lengths, dtype=float)
    phi = _absolute(q)
    cx = lengths * np.cos(phi)
    cy = lengths * np.sin(phi)
    # reverse cumulative sums: column i sums segments i..n-1
    jx = np.flip(np.cumsum(np.flip(cx, -1), -1), -1)
    jy = np.flip(np.cumsum(np.flip(cy, -1), -1), -1)
    return np.stack([jx, jy], axis=-2)


def joint_velocities_to_endpoint(lengths: np.ndarray, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Endpoint velocity [m/s], shape ``(..., 2)``, from ``q`` [rad] and ``qd`` [rad/s]."""
    return np.einsum("...ij,...j->...i", jacobian(lengths, q), np.asarray(qd, dtype=float))


# --- compiled kernels (no allocation) ---------------------------------------------------


@njit(nogil=True, error_model="numpy", inline="always")
def trig_kernel(n, q, s, c):  # pragma: no cover - compiled
    """Fill ``s``/``c`` with sin/cos of the absolute angles of the ``n`` joints ``q`` [rad]."""
    phi = 0.0
    for i in range(n):
        phi += q[i]
        s[i] = math.sin(phi)
        c[i] = math.cos(phi)


@njit(nogil=True, error_model="numpy", inline="always")
def endpoint_jacobian_kernel(n, lengths, s, c, p, jac):  # pragma: no cover - compiled
    """Endpoint ``p`` [m] and Jacobian ``jac`` [m/rad] from precomputed sin/cos."""
    jx = 0.0
    jy = 0.0
    for i in range(n - 1, -1, -1):
        jx += lengths[i] * c[i]
        jy += lengths[i] * s[i]
        jac[0, i] = jx
        jac[1, i] = jy
    px = 0.0
    py = 0.0
    for i in range(n):
        px += lengths[i] * s[i]
        py -= lengths[i] * c[i]
    p[0] = px
    p[1] = py
