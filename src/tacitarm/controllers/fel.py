"""Feedback-error learning (Kawato et al. 1987; Kawato and Gomi 1992).

The contrast the paper argues against. A joint-space feedback controller
tracks a *desired joint trajectory* ``theta_d(t)``, and a learned
feedforward, an inverse-dynamics map, is trained with the feedback torque as
its error signal, so that the feedback's share of the work fades as the
feedforward learns the torque the trajectory needs::

    tau_fb = Kp (theta_d - theta) + Kd (thetadot_d - thetadot) - k J^T (p - r)
    tau_ff = W^T phi(t)
    dW/dt  = eta phi(t) tau_fb^T

The controller is blind to the dynamics: the desired trajectory is a table
of joint angles and velocities over one period (a kinematic plan made outside
the controller, see :mod:`tacitarm.experiments.contrasts`), and the
feedforward is linear in fixed basis functions.

Approximator
------------
``phi`` is a truncated Fourier series of the task's phase ``s = 2 pi (t mod
T) / T``: ``(1, cos s, sin s, ..., cos H s, sin H s)``, ``2 H + 1``
functions. On a periodic task with a fixed desired trajectory the desired
state ``(theta_d, thetadot_d, thetaddot_d)`` is itself a function of the
phase, so a map of the phase can represent the inverse dynamics along the
trajectory exactly up to harmonic ``H``, and the weights converge to the
Fourier coefficients of the torque the trajectory needs (the smooth torque of
this task is dominated by its first few harmonics). It is a memory of this one
movement: unlike radial basis functions over the desired state it does not
generalise to another trajectory. With ``H = 0`` (one constant basis
function) and the paper's task-space feedback, the rule is tacit learning's
integral with ``C = eta``: tacit learning is the one-basis-function special
case of this rule, as the paper's discussion says ("a special form of FEL").

Learning rate
-------------
Averaged over a cycle, harmonic ``m`` of the feedforward error decays at the
rate ``(eta / 2) Re T(j m w)`` (the constant at ``eta Re T(0) = eta``), where
``T = (Kd s + Kp) / (I s^2 + Kd s + Kp)`` is the joint's closed feedback
loop. ``Re T(j w) > 0`` at every frequency when ``Kd^2 >= Kp I`` (damping
ratio >= 0.5), so the defaults are chosen with that damping and learning is
stable at every harmonic; ``eta`` [1/s] then sets the time constants: the
default 0.5 1/s moves about 40 % of a harmonic's torque error into the
feedforward per 2 s cycle (time constant 4 s, the constant term 2 s), slow
against the loop (its natural frequencies are 6 to 10 rad/s) so that the
averaging holds. See :class:`FELGains`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from tacitarm import _validation as v
from tacitarm.controllers.base import Controller, ControlOutput, Observation
from tacitarm.kernel import Kernel, fma

__all__ = ["DesiredTrajectory", "FELController", "FELGains", "fel_step"]


@dataclass(frozen=True, eq=False)
class DesiredTrajectory:
    """A periodic desired joint trajectory as a table over one period.

    Parameters
    ----------
    q : array_like, shape (K, n)
        Desired joint angles [rad] at ``t_k = k T / K``, ``k = 0 .. K - 1``.
    qd : array_like, shape (K, n)
        Desired joint velocities [rad/s] at the same times.
    period : float
        Period ``T`` [s], > 0; the table repeats with it (``t = 0`` is row 0).
    source : str
        How the table was made (stored with a result), for example
        ``"ik-nullspace"`` or ``"optimal-abs_work"``.

    Notes
    -----
    Between rows the controller interpolates linearly (periodically: the row
    after ``K - 1`` is row 0). The arrays are stored as read-only copies.
    """

    q: np.ndarray
    qd: np.ndarray
    period: float
    source: str = "table"

    def __post_init__(self) -> None:
        q = v.array("desired q [rad]", self.q, (None, None)).copy()
        if q.shape[0] < 2 or q.shape[1] < 1:
            raise v.ParameterError(
                f"desired q [rad] must hold at least 2 rows and 1 joint, got shape {q.shape}"
            )
        qd = v.array("desired qd [rad/s]", self.qd, q.shape).copy()
        q.setflags(write=False)
        qd.setflags(write=False)
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "qd", qd)
        object.__setattr__(self, "period", v.real("period [s]", self.period, positive=True))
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

    def at(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Desired angles [rad] and velocities [rad/s] at time(s) ``t`` [s], as the controller
        reads them (periodic linear interpolation); shapes ``(..., n)``."""
        t = np.asarray(t, dtype=float)
        K = self.nodes
        s = np.mod(t, self.period) / self.period * K
        k = np.floor(s).astype(np.int64)
        f = (s - k)[..., None]
        k = k % K
        k1 = (k + 1) % K
        return (
            (1.0 - f) * self.q[k] + f * self.q[k1],
            (1.0 - f) * self.qd[k] + f * self.qd[k1],
        )

    def describe(self) -> dict[str, Any]:
        """Source, period [s] and number of rows (what is stored with a result)."""
        return {"source": self.source, "period": self.period, "nodes": self.nodes}


@dataclass(frozen=True)
class FELGains:
    """Gains and learning settings of :class:`FELController`.

    Parameters
    ----------
    Kp : sequence of float
        Diagonal joint stiffness about the desired angles [N m/rad], >= 0; its
        length sets the number of joints. Default ``(4.0, 2.5, 0.2)``: the
        diagonal of the paper's task-space stiffness ``k J^T J + A`` at the
        start posture (k = 20 N/m), so that the feedback is as stiff as the
        paper's PD at the start.
    Kd : float or sequence of float
        Diagonal joint damping about the desired velocities [N m s/rad], >= 0.
        Default ``(1.0, 0.5, 0.04)``: damping ratio about 0.75 on the paper's
        arm, above the 0.5 that keeps learning stable at every harmonic (see
        the module docstring).
    k : float
        Task-space stiffness [N/m] of an optional extra term ``-k J^T (p - r)``,
        >= 0 (default 0: joint-space feedback only).
    eta : float
        Learning rate [1/s], >= 0 (default 0.5; see the module docstring).
    n_harmonics : int
        Harmonics ``H`` of the Fourier basis, >= 0 (default 8: ``2 H + 1 = 17``
        basis functions per joint, up to 4 Hz on the paper's 0.5 Hz task).
    """

    Kp: tuple[float, ...] = (4.0, 2.5, 0.2)
    Kd: Any = (1.0, 0.5, 0.04)
    k: float = 0.0
    eta: float = 0.5
    n_harmonics: int = 8

    def __post_init__(self) -> None:
        Kp = v.vector("Kp [N m/rad]", self.Kp, nonnegative=True)
        if len(Kp) < 1:
            raise v.ParameterError("Kp [N m/rad] must hold one gain per joint, got none")
        object.__setattr__(self, "Kp", Kp)
        object.__setattr__(self, "Kd", v.diagonal("Kd [N m s/rad]", self.Kd, len(Kp)))
        object.__setattr__(self, "k", v.real("k [N/m]", self.k, nonnegative=True))
        object.__setattr__(self, "eta", v.real("eta [1/s]", self.eta, nonnegative=True))
        object.__setattr__(
            self, "n_harmonics", v.integer("n_harmonics", self.n_harmonics, minimum=0)
        )

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return len(self.Kp)

    @property
    def n_basis(self) -> int:
        """Basis functions per joint, ``2 H + 1``."""
        return 2 * self.n_harmonics + 1

    def replace(self, **changes: Any) -> FELGains:
        """Return a validated copy with ``changes`` applied; unknown keys raise."""
        return v.replace_fields(self, changes, "gain")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready values."""
        return v.to_mapping(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> FELGains:
        """Build from :meth:`to_dict` output; unknown keys raise."""
        return v.from_mapping(cls, data)


@njit(nogil=True, error_model="numpy", inline="always")
def fel_step(n, t, dt, q, qd, p, jac, r, rd, rdd, params, state, fb, ff):
    """One control step of feedback-error learning (signature of :mod:`tacitarm.kernel`).

    ``params = (Kp, Kd, k, q_table, qd_table, period, n_harmonics, eta, learn)``,
    ``state = (weights,)`` with ``weights`` of shape ``(2 H + 1, n)``.

    ``fb = Kp (q_d - q) + Kd (qd_d - qd) - k J^T (p - r)`` [N m] with the
    desired state interpolated from the tables at the phase of ``t``;
    ``ff = W^T phi`` [N m] with the weights before this step; then, when
    learning, ``W += eta phi fb^T dt``. The Fourier basis ``phi`` is made by
    the angle-addition recurrence from one sine and one cosine, and never
    stored. Allocation-free.
    """  # pragma: no cover - compiled
    Kp, Kd, k, q_tab, qd_tab, period, H, eta, learn = params
    W = state[0]
    K = q_tab.shape[0]
    tm = t % period
    s = tm / period * K
    i0 = math.floor(s)
    f = s - i0
    i0 = i0 % K
    i1 = (i0 + 1) % K
    dx = p[0] - r[0]
    dy = p[1] - r[1]
    for i in range(n):
        qdes = (1.0 - f) * q_tab[i0, i] + f * q_tab[i1, i]
        qddes = (1.0 - f) * qd_tab[i0, i] + f * qd_tab[i1, i]
        fb[i] = (
            Kp[i] * (qdes - q[i]) + Kd[i] * (qddes - qd[i]) - k * (jac[0, i] * dx + jac[1, i] * dy)
        )
        ff[i] = W[0, i]
    g = eta * dt
    if learn:
        for i in range(n):
            W[0, i] += g * fb[i]
    th = 2.0 * math.pi * tm / period
    c1 = math.cos(th)
    s1 = math.sin(th)
    c = 1.0
    sn = 0.0
    for m in range(H):
        c, sn = c * c1 - sn * s1, sn * c1 + c * s1
        a = 2 * m + 1
        b = a + 1
        for i in range(n):
            ff[i] += fma(W[a, i], c, W[b, i] * sn)
        if learn:
            for i in range(n):
                W[a, i] = fma(g * c, fb[i], W[a, i])
                W[b, i] = fma(g * sn, fb[i], W[b, i])


class WeightLearner(Controller):
    """What the feedback-error learners share: learned basis weights ``weights_`` [N m].

    Subclasses name the types of their desired trajectory and gains
    (``_desired_type``, ``_gains_type``: the gains with ``n_joints``,
    ``n_basis``, ``Kp``, ``Kd``, ``k`` and ``eta``; the desired trajectory with
    ``n_joints``, ``describe()`` and ``at(t)`` giving the desired angles
    [rad] and velocities [rad/s] first), and implement ``kind``,
    ``basis(t)`` and ``kernel``. The constructor checks the arguments and
    :meth:`compute` is the law of both learners in numpy:
    ``fb = Kp (q_d - q) + Kd (qd_d - qd) - k J^T (p - r)``,
    ``ff = W^T phi``, then ``W += eta dt phi fb^T`` when learning.
    """

    _desired_type: type = object
    _gains_type: type = object

    def __init__(self, desired: Any, gains: Any | None = None, *, learning: bool = True) -> None:
        want_d, want_g = self._desired_type.__name__, self._gains_type.__name__
        if not isinstance(desired, self._desired_type):
            raise v.ParameterError(f"desired must be a {want_d}, got {type(desired).__name__}")
        if gains is None:
            gains = self._gains_type()
        if not isinstance(gains, self._gains_type):
            raise v.ParameterError(f"gains must be a {want_g} or None, got {type(gains).__name__}")
        if gains.n_joints != desired.n_joints:
            raise v.ParameterError(
                f"gains are for {gains.n_joints} joints (Kp = {list(gains.Kp)}), but the desired "
                f"trajectory has {desired.n_joints}; give one Kp per joint"
            )
        if not isinstance(learning, bool):
            raise v.ParameterError(f"learning must be True or False, got {learning!r}")
        self.desired = desired
        self.gains = gains
        self.learning = learning
        self.n_joints = desired.n_joints
        self.weights_ = np.zeros((gains.n_basis, desired.n_joints))

    def reset(self) -> None:
        self.weights_ = np.zeros((self.gains.n_basis, self.n_joints))

    def compute(self, obs: Observation) -> ControlOutput:
        g = self.gains
        qdes, qddes = self.desired.at(obs.t)[:2]
        fb = (
            np.asarray(g.Kp) * (qdes - np.asarray(obs.q))
            + np.asarray(g.Kd) * (qddes - np.asarray(obs.qd))
            - g.k * (np.asarray(obs.jacobian).T @ (np.asarray(obs.endpoint) - obs.target))
        )
        phi = self.basis(obs.t)
        ff = phi @ self.weights_
        if self.learning:
            self.weights_ = self.weights_ + np.outer((g.eta * obs.dt) * phi, fb)
        return ControlOutput(fb, ff)

    def feedforward_at(self, t) -> np.ndarray:
        """The learned feedforward [N m] at time(s) ``t`` [s], shape ``(..., n)``."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.stack([self.basis(float(x)) @ self.weights_ for x in t.ravel()])
        return out.reshape(*t.shape, self.n_joints)

    def get_state(self) -> dict[str, np.ndarray]:
        """``{"weights_": ...}``, the basis weights [N m] (a copy)."""
        return {"weights_": np.array(self.weights_, dtype=float)}

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        """Set :attr:`weights_` from ``state["weights_"]`` [N m], shape ``(2 H + 1, n)``."""
        unknown = sorted(set(state) - {"weights_"})
        if unknown:
            raise v.ParameterError(f"unknown state {unknown}; allowed is ['weights_']")
        if "weights_" in state:
            self.weights_ = v.array(
                "weights_ [N m]", state["weights_"], (self.gains.n_basis, self.n_joints)
            ).copy()

    def describe(self) -> dict[str, Any]:
        """Kind, class, learning flag, gains and the desired trajectory's summary."""
        cls = type(self)
        return {
            "kind": self.kind,
            "class": f"{cls.__module__}.{cls.__qualname__}",
            "learning": self.learning,
            "gains": self.gains.to_dict(),
            "desired": self.desired.describe(),
        }

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.gains!r}, desired={self.desired.describe()})"


class FELController(WeightLearner):
    """Feedback-error learning about a desired joint trajectory (see the module docstring).

    Parameters
    ----------
    desired : DesiredTrajectory
        The desired joint trajectory over one period (a kinematic plan: the
        controller only reads it by phase).
    gains : FELGains, optional
        Feedback gains and learning settings (the defaults of :class:`FELGains`).
    learning : bool
        Update the weights (default). With ``False`` the weights are frozen:
        their feedforward is still applied (zero after :meth:`reset`).

    Attributes
    ----------
    weights_ : ndarray, shape (2 H + 1, n)
        Weights of the Fourier basis [N m]: row 0 the constant, rows
        ``2 m - 1`` and ``2 m`` the cosine and sine of harmonic ``m``;
        :meth:`reset` zeroes them.

    Notes
    -----
    Runs on the compiled loop through :meth:`kernel` (:func:`fel_step`);
    :meth:`compute` is the same law in numpy, tied to it by parity tests.
    """

    kind = "fel"
    _desired_type = DesiredTrajectory
    _gains_type = FELGains

    def basis(self, t: float) -> np.ndarray:
        """The basis ``phi`` [-] at ``t`` [s], shape ``(2 H + 1,)`` (the kernel's recurrence)."""
        g = self.gains
        T = self.desired.period
        th = 2.0 * math.pi * (t % T) / T
        c1, s1 = math.cos(th), math.sin(th)
        phi = np.empty(g.n_basis)
        phi[0] = 1.0
        c, sn = 1.0, 0.0
        for m in range(g.n_harmonics):
            c, sn = c * c1 - sn * s1, sn * c1 + c * s1
            phi[2 * m + 1] = c
            phi[2 * m + 2] = sn
        return phi

    def kernel(self) -> Kernel:
        """The compiled law :func:`fel_step`; ``state = (weights,)``."""
        g, d = self.gains, self.desired
        params = (
            np.array(g.Kp, dtype=float),
            np.array(g.Kd, dtype=float),
            float(g.k),
            np.ascontiguousarray(d.q, dtype=float),
            np.ascontiguousarray(d.qd, dtype=float),
            float(d.period),
            int(g.n_harmonics),
            float(g.eta),
            bool(self.learning),
        )
        return Kernel(fel_step, params, (np.array(self.weights_, dtype=float),), ("weights_",))
