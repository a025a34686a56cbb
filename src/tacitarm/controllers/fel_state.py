"""Feedback-error learning with basis functions of the desired state (FEL that generalises).

:class:`tacitarm.controllers.fel.FELController` learns a Fourier series of a
periodic task's phase: a memory of one movement. On centre-out reaching the
trials go to 8 targets in a random order, so the feedforward must be a map
of the *desired state* instead, the inverse dynamics' own arguments::

    tau_fb = Kp (q_d - q) + Kd (qd_d - qd) - k J^T (p - r)
    tau_ff = W^T phi(q_d, qd_d, qdd_d)
    dW/dt  = eta phi tau_fb^T

The desired joint trajectory is a *time table* over the whole run (rows of
``q_d``, ``qd_d`` and ``qdd_d`` every ``h`` seconds from ``t = 0``, read by
linear interpolation and held at the last row), a kinematic plan made outside
the controller (see :mod:`tacitarm.experiments.forcefield_fel`).

Basis
-----
One basis ``phi`` of ``m = 1 + 4 n + n (n - 1)`` dimensionless functions (19
for the paper's 3 joints) shared by the joints, ``W`` of shape ``(m, n)`` [N m]:

* ``1``: a constant (offsets);
* ``cos a_j, sin a_j`` with ``a_j = q_d1 + ... + q_dj`` the desired absolute
  angle of segment ``j``: gravity is exactly linear in these;
* ``qdd_dj / A``: the inertia at a reference posture (``A`` [rad/s^2] scales
  the feature to about one);
* ``qd_dj / V``: viscous joint damping (``V`` [rad/s]);
* ``cos(q_dc) qdd_dj / A`` for ``c = 2 .. n`` and every ``j``: the inertia's
  dependence on the relative angles of the elbow and wrist (the mass matrix
  is linear in ``1, cos q_2, cos q_3, cos(q_2 + q_3)``; the last is left out).

Velocity-product (Coriolis) terms are left out: on a 0.1 m reach in 0.5 s they
are a few per cent of the torque. The basis is fixed and blind to the arm's
masses; the rule finds the weights.

Learning rate
-------------
The squared norm of ``phi`` is about ``1 + n`` at rest (each cosine-sine pair
adds one), so the weights' dominant (gravity) direction learns at a rate of
about ``(1 + n) eta``: the default ``eta = 0.5`` 1/s gives a time constant of
about 0.5 s on the paper's arm, slow against the joint loop's natural
frequencies (6 to 10 rad/s). The other directions (the inertia features are
non-zero only during the reaches) learn over several trials.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from tacitarm import _validation as v
from tacitarm.controllers.fel import WeightLearner
from tacitarm.kernel import Kernel, fma

__all__ = [
    "DesiredTable",
    "StateFELController",
    "StateFELGains",
    "n_state_basis",
    "state_fel_step",
]


def n_state_basis(n: int) -> int:
    """Number of basis functions for ``n`` joints, ``1 + 4 n + n (n - 1)``."""
    return 1 + 4 * n + n * (n - 1)


@dataclass(frozen=True, eq=False)
class DesiredTable:
    """A desired joint trajectory as a time table over a whole run.

    Parameters
    ----------
    q, qd, qdd : array_like, shape (K, n)
        Desired joint angles [rad], velocities [rad/s] and accelerations
        [rad/s^2] at ``t_k = k h``, ``k = 0 .. K - 1``.
    step : float
        Row spacing ``h`` [s], > 0.
    source : str
        How the table was made (stored with a result).

    Notes
    -----
    Between rows the controller interpolates linearly; after the last row it
    holds the last row. The arrays are stored as read-only copies.
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    step: float
    source: str = "table"

    def __post_init__(self) -> None:
        q = v.array("desired q [rad]", self.q, (None, None)).copy()
        if q.shape[0] < 2 or q.shape[1] < 1:
            raise v.ParameterError(
                f"desired q [rad] must hold at least 2 rows and 1 joint, got shape {q.shape}"
            )
        qd = v.array("desired qd [rad/s]", self.qd, q.shape).copy()
        qdd = v.array("desired qdd [rad/s^2]", self.qdd, q.shape).copy()
        for a in (q, qd, qdd):
            a.setflags(write=False)
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "qd", qd)
        object.__setattr__(self, "qdd", qdd)
        object.__setattr__(self, "step", v.real("step [s]", self.step, positive=True))
        if not isinstance(self.source, str):
            raise v.ParameterError(f"source must be a str, got {v._fmt(self.source)}")

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return int(self.q.shape[1])

    @property
    def nodes(self) -> int:
        """Rows of the table ``K``."""
        return int(self.q.shape[0])

    @property
    def duration(self) -> float:
        """Time of the last row [s]."""
        return (self.nodes - 1) * self.step

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Desired angles [rad], velocities [rad/s] and accelerations [rad/s^2] at ``t`` [s]."""
        i0, i1, f = _index(float(t), self.step, self.nodes)
        return tuple((1.0 - f) * a[i0] + f * a[i1] for a in (self.q, self.qd, self.qdd))

    def describe(self) -> dict[str, Any]:
        """Source, row spacing [s] and number of rows (what is stored with a result)."""
        return {"source": self.source, "step": self.step, "nodes": self.nodes}


@dataclass(frozen=True)
class StateFELGains:
    """Gains and learning settings of :class:`StateFELController`.

    Parameters
    ----------
    Kp : sequence of float
        Diagonal joint stiffness about the desired angles [N m/rad], >= 0; its
        length sets the number of joints. Default ``(4.0, 2.5, 0.2)``, as
        :class:`tacitarm.controllers.fel.FELGains` (the paper's task-space
        stiffness at the start posture).
    Kd : float or sequence of float
        Diagonal joint damping [N m s/rad], >= 0. Default ``(1.0, 0.5, 0.04)``.
    k : float
        Task-space stiffness [N/m] of an optional term ``-k J^T (p - r)``, >= 0
        (default 0).
    eta : float
        Learning rate [1/s], >= 0 (default 0.5; see the module docstring).
    acc_scale : float
        ``A`` [rad/s^2] dividing the acceleration features, > 0 (default 10,
        about the peak joint acceleration of a 0.1 m, 0.5 s reach).
    vel_scale : float
        ``V`` [rad/s] dividing the velocity features, > 0 (default 1).
    """

    Kp: tuple[float, ...] = (4.0, 2.5, 0.2)
    Kd: Any = (1.0, 0.5, 0.04)
    k: float = 0.0
    eta: float = 0.5
    acc_scale: float = 10.0
    vel_scale: float = 1.0

    def __post_init__(self) -> None:
        Kp = v.vector("Kp [N m/rad]", self.Kp, nonnegative=True)
        if len(Kp) < 1:
            raise v.ParameterError("Kp [N m/rad] must hold one gain per joint, got none")
        object.__setattr__(self, "Kp", Kp)
        object.__setattr__(self, "Kd", v.diagonal("Kd [N m s/rad]", self.Kd, len(Kp)))
        object.__setattr__(self, "k", v.real("k [N/m]", self.k, nonnegative=True))
        object.__setattr__(self, "eta", v.real("eta [1/s]", self.eta, nonnegative=True))
        object.__setattr__(
            self, "acc_scale", v.real("acc_scale [rad/s^2]", self.acc_scale, positive=True)
        )
        object.__setattr__(
            self, "vel_scale", v.real("vel_scale [rad/s]", self.vel_scale, positive=True)
        )

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return len(self.Kp)

    @property
    def n_basis(self) -> int:
        """Basis functions ``m`` (shared by the joints)."""
        return n_state_basis(self.n_joints)

    def replace(self, **changes: Any) -> StateFELGains:
        """Return a validated copy with ``changes`` applied; unknown keys raise."""
        return v.replace_fields(self, changes, "gain")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready values."""
        return v.to_mapping(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> StateFELGains:
        """Build from :meth:`to_dict` output; unknown keys raise."""
        return v.from_mapping(cls, data)


def _index(t: float, h: float, K: int) -> tuple[int, int, float]:
    """Rows and weight of the table read at ``t`` (the kernel's arithmetic)."""
    s = t / h
    i0 = math.floor(s)
    if i0 >= K - 1:
        return K - 1, K - 1, 0.0
    return i0, i0 + 1, s - i0


@njit(nogil=True, error_model="numpy", inline="always")
def _learn(n, k, ph, W, fb, ff, g, learn):  # pragma: no cover - compiled
    """Add basis function ``k`` of value ``ph`` to ``ff`` and, when learning, update its row."""
    for i in range(n):
        ff[i] = fma(W[k, i], ph, ff[i])
    if learn:
        for i in range(n):
            W[k, i] = fma(g * ph, fb[i], W[k, i])


@njit(nogil=True, error_model="numpy", inline="always")
def state_fel_step(n, t, dt, q, qd, p, jac, r, rd, rdd, params, state, fb, ff):
    """One control step of state-basis FEL (signature of :mod:`tacitarm.kernel`).

    ``params = (Kp, Kd, k, q_table, qd_table, qdd_table, step, acc_scale,
    vel_scale, eta, learn)``, ``state = (weights,)`` with ``weights`` of shape
    ``(m, n)``, ``m = 1 + 4 n + n (n - 1)``.

    ``fb = Kp (q_d - q) + Kd (qd_d - qd) - k J^T (p - r)`` [N m] with the
    desired state interpolated from the tables at ``t``; ``ff = W^T phi``
    [N m] with the weights before this step; then, when learning,
    ``W += eta phi fb^T dt``. The basis functions (see the module docstring)
    are made one at a time and never stored. Allocation-free.
    """  # pragma: no cover - compiled
    Kp, Kd, k, q_tab, qd_tab, qdd_tab, h, A, V, eta, learn = params
    W = state[0]
    K = q_tab.shape[0]
    s = t / h
    i0 = math.floor(s)
    f = s - i0
    i1 = i0 + 1
    if i0 >= K - 1:
        i0 = K - 1
        i1 = K - 1
        f = 0.0
    dx = p[0] - r[0]
    dy = p[1] - r[1]
    for i in range(n):
        qdes = (1.0 - f) * q_tab[i0, i] + f * q_tab[i1, i]
        qddes = (1.0 - f) * qd_tab[i0, i] + f * qd_tab[i1, i]
        fb[i] = (
            Kp[i] * (qdes - q[i]) + Kd[i] * (qddes - qd[i]) - k * (jac[0, i] * dx + jac[1, i] * dy)
        )
        ff[i] = 0.0
    g = eta * dt
    _learn(n, 0, 1.0, W, fb, ff, g, learn)
    a = 0.0
    for j in range(n):
        a += (1.0 - f) * q_tab[i0, j] + f * q_tab[i1, j]
        _learn(n, 1 + 2 * j, math.cos(a), W, fb, ff, g, learn)
        _learn(n, 2 + 2 * j, math.sin(a), W, fb, ff, g, learn)
    for j in range(n):
        acc = ((1.0 - f) * qdd_tab[i0, j] + f * qdd_tab[i1, j]) / A
        _learn(n, 1 + 2 * n + j, acc, W, fb, ff, g, learn)
    for j in range(n):
        vel = ((1.0 - f) * qd_tab[i0, j] + f * qd_tab[i1, j]) / V
        _learn(n, 1 + 3 * n + j, vel, W, fb, ff, g, learn)
    for c in range(1, n):
        cc = math.cos((1.0 - f) * q_tab[i0, c] + f * q_tab[i1, c])
        for j in range(n):
            acc = ((1.0 - f) * qdd_tab[i0, j] + f * qdd_tab[i1, j]) / A
            _learn(n, 1 + 4 * n + (c - 1) * n + j, cc * acc, W, fb, ff, g, learn)


class StateFELController(WeightLearner):
    """Feedback-error learning with a basis of the desired state (see the module docstring).

    Parameters
    ----------
    desired : DesiredTable
        The desired joint trajectory over the run (a kinematic plan, read by time).
    gains : StateFELGains, optional
        Feedback gains and learning settings (the defaults of :class:`StateFELGains`).
    learning : bool
        Update the weights (default). With ``False`` they are frozen (their
        feedforward still applies; zero after :meth:`reset`).

    Attributes
    ----------
    weights_ : ndarray, shape (m, n)
        Weights of the basis [N m], in the order of :meth:`basis`; :meth:`reset`
        zeroes them.

    Notes
    -----
    Runs on the compiled loop through :meth:`kernel` (:func:`state_fel_step`);
    :meth:`compute` is the same law in numpy. The table should cover the run:
    after its last row the desired state is held.
    """

    kind = "fel_state"
    _desired_type = DesiredTable
    _gains_type = StateFELGains

    def basis(self, t: float) -> np.ndarray:
        """The basis ``phi`` [-] at ``t`` [s], shape ``(m,)`` (the kernel's order)."""
        g = self.gains
        n = self.n_joints
        qdes, qddes, qdddes = self.desired.at(t)
        a = np.cumsum(qdes)
        acc = qdddes / g.acc_scale
        cs = np.empty(2 * n)
        cs[0::2] = np.cos(a)
        cs[1::2] = np.sin(a)
        coupled = (np.cos(qdes[1:])[:, None] * acc[None, :]).ravel()
        return np.concatenate(([1.0], cs, acc, qddes / g.vel_scale, coupled))

    def kernel(self) -> Kernel:
        """The compiled law :func:`state_fel_step`; ``state = (weights,)``."""
        g, d = self.gains, self.desired
        params = (
            np.array(g.Kp, dtype=float),
            np.array(g.Kd, dtype=float),
            float(g.k),
            np.ascontiguousarray(d.q, dtype=float),
            np.ascontiguousarray(d.qd, dtype=float),
            np.ascontiguousarray(d.qdd, dtype=float),
            float(d.step),
            float(g.acc_scale),
            float(g.vel_scale),
            float(g.eta),
            bool(self.learning),
        )
        return Kernel(
            state_fel_step, params, (np.array(self.weights_, dtype=float),), ("weights_",)
        )
