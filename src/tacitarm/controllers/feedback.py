"""Task-space feedback (eq. 1) and tacit learning (eq. 2) of Hayashibe & Shimoda (2014).

Feedback, eq. 1::

    tau1 = -J(theta)^T k (p - r) - A (theta - theta0) - B thetadot

Tacit learning, eq. 2::

    tau2 = tau1 + C * integral_0^t tau1 dt

``J`` is the kinematic endpoint Jacobian, ``p`` the endpoint, ``r`` the
target, ``theta0`` the neutral posture; ``A``, ``B`` and ``C`` are diagonal.
The feedback part is ``tau1`` and the feedforward part the ``C`` integral.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from tacitarm import _validation as v
from tacitarm.controllers._kernels import task_space_step
from tacitarm.controllers.base import Controller, ControlOutput, Observation
from tacitarm.kernel import Kernel

__all__ = [
    "FeedbackController",
    "TacitLearningController",
    "TaskSpaceController",
    "TaskSpaceGains",
    "eq1_feedback",
]


@dataclass(frozen=True)
class TaskSpaceGains:
    """Gains of the task-space feedback family.

    Parameters
    ----------
    neutral : sequence of float
        Neutral posture ``theta0`` [rad]; its length sets the number of joints.
    k : float
        Task-space proportional gain [N/m], >= 0.
    A : float or sequence of float
        Diagonal joint stiffness about the neutral posture [N m/rad], >= 0.
    B : float or sequence of float
        Diagonal joint damping [N m s/rad], >= 0.
    C : float or sequence of float
        Diagonal gain on the integral of the feedback torque [1/s], >= 0.
        Used (applied) only by tacit learning; feedback control computes the
        term for reference and does not apply it.

    A scalar gain means the same gain on every joint.
    """

    neutral: tuple[float, ...]
    k: float = 20.0
    A: Any = 0.0
    B: Any = 0.0
    C: Any = 0.0

    def __post_init__(self) -> None:
        neutral = v.vector("neutral [rad]", self.neutral)
        if len(neutral) < 1:
            raise v.ParameterError("neutral [rad] must hold one angle per joint, got none")
        n = len(neutral)
        object.__setattr__(self, "neutral", neutral)
        object.__setattr__(self, "k", v.real("k [N/m]", self.k, nonnegative=True))
        object.__setattr__(self, "A", v.diagonal("A [N m/rad]", self.A, n))
        object.__setattr__(self, "B", v.diagonal("B [N m s/rad]", self.B, n))
        object.__setattr__(self, "C", v.diagonal("C [1/s]", self.C, n))

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return len(self.neutral)

    def replace(self, **changes: Any) -> TaskSpaceGains:
        """Return a validated copy with ``changes`` applied; unknown keys raise."""
        return v.replace_fields(self, changes, "gain")

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready values."""
        return v.to_mapping(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TaskSpaceGains:
        """Build from :meth:`to_dict` output; unknown keys raise."""
        return v.from_mapping(cls, data)


def eq1_feedback(gains: TaskSpaceGains, obs: Observation, q_ref=None, qd_ref=None) -> np.ndarray:
    """Eq. 1's feedback torque ``tau_1`` [N m], in numpy: the one written law.

    ``-k J^T (p - r) - A (theta - theta_ref) - B (thetadot - thetadot_ref)``,
    with ``theta_ref`` the neutral posture and ``thetadot_ref`` zero unless
    given (a reference orbit, as the feedforward replay uses). The compiled
    kernel (:func:`tacitarm.controllers._kernels.task_space_step`) is tied to
    it by parity tests.

    Parameters
    ----------
    gains : TaskSpaceGains
        ``k`` [N/m], ``A`` [N m/rad], ``B`` [N m s/rad] and the neutral posture [rad].
    obs : Observation
        What the controller senses.
    q_ref, qd_ref : array_like, optional
        Reference angles [rad] and velocities [rad/s] instead of the neutral
        posture and rest.
    """
    dp = np.asarray(obs.endpoint) - np.asarray(obs.target)
    q_ref = np.asarray(gains.neutral) if q_ref is None else np.asarray(q_ref)
    damping = (
        np.asarray(gains.B) * np.asarray(obs.qd)
        if qd_ref is None
        else np.asarray(gains.B) * (np.asarray(obs.qd) - np.asarray(qd_ref))
    )
    return (
        -gains.k * (np.asarray(obs.jacobian).T @ dp)
        - np.asarray(gains.A) * (np.asarray(obs.q) - q_ref)
        - damping
    )


class TaskSpaceController(Controller):
    """Eq. 1 (``learning=False``) or eq. 2 (``learning=True``).

    Parameters
    ----------
    gains : TaskSpaceGains
        The gains (stored unchanged).
    learning : bool
        Apply the learned feedforward ``C * integral(tau1)``.

    Attributes
    ----------
    integral_ : ndarray, shape (n,)
        Integral of the feedback torque so far [N m s]; :meth:`reset` zeroes it.

    Notes
    -----
    The simulation runs these controllers on the compiled loop through
    :meth:`kernel` (:func:`tacitarm.controllers._kernels.task_space_step`);
    :meth:`compute` is the same law in numpy, used on the plain-Python path
    and tied to the kernel by parity tests. Both paths leave the learned
    integral in :attr:`integral_` after a run.
    """

    kind = "task_space"

    def __init__(self, gains: TaskSpaceGains, *, learning: bool) -> None:
        if not isinstance(gains, TaskSpaceGains):
            raise v.ParameterError(f"gains must be a TaskSpaceGains, got {type(gains).__name__}")
        if not isinstance(learning, bool):
            raise v.ParameterError(f"learning must be True or False, got {learning!r}")
        self.gains = gains
        self.learning = learning
        self.n_joints = gains.n_joints
        self.integral_ = np.zeros(gains.n_joints)

    def reset(self) -> None:
        self.integral_ = np.zeros(self.gains.n_joints)

    def compute(self, obs: Observation) -> ControlOutput:
        g = self.gains
        fb = eq1_feedback(g, obs)
        ff = np.asarray(g.C) * self.integral_ if self.learning else np.zeros_like(fb)
        self.integral_ = self.integral_ + fb * obs.dt
        return ControlOutput(fb, ff)

    def kernel(self) -> Kernel:
        """The compiled law: ``params = (k, A, B, C, neutral, learn)``, ``state = (integral,)``."""
        g = self.gains
        params = (
            float(g.k),
            np.array(g.A, dtype=float),
            np.array(g.B, dtype=float),
            np.array(g.C, dtype=float),
            np.array(g.neutral, dtype=float),
            bool(self.learning),
        )
        return Kernel(
            task_space_step, params, (np.array(self.integral_, dtype=float),), ("integral_",)
        )

    def get_state(self) -> dict[str, np.ndarray]:
        """``{"integral_": ...}``, the integral of the feedback torque [N m s] (a copy)."""
        return {"integral_": np.array(self.integral_, dtype=float)}

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        """Set :attr:`integral_` from ``state["integral_"]`` [N m s]."""
        unknown = sorted(set(state) - {"integral_"})
        if unknown:
            raise v.ParameterError(f"unknown state {unknown}; allowed is ['integral_']")
        if "integral_" in state:
            self.integral_ = v.array(
                "integral_ [N m s]", state["integral_"], (self.gains.n_joints,)
            ).copy()

    def describe(self) -> dict[str, Any]:
        """Kind, class, learning flag and gains, as stored with a result."""
        cls = type(self)
        return {
            "kind": self.kind,
            "class": f"{cls.__module__}.{cls.__qualname__}",
            "learning": self.learning,
            "gains": self.gains.to_dict(),
        }

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.gains!r})"


class FeedbackController(TaskSpaceController):
    """Feedback control, eq. 1 (the paper's "PD" and, with 4k, "high-gain PD")."""

    def __init__(self, gains: TaskSpaceGains) -> None:
        super().__init__(gains, learning=False)


class TacitLearningController(TaskSpaceController):
    """Tacit learning, eq. 2: eq. 1 plus ``C`` times the integral of its torque."""

    def __init__(self, gains: TaskSpaceGains) -> None:
        super().__init__(gains, learning=True)
        if all(c == 0.0 for c in gains.C) or any(math.isnan(c) for c in gains.C):
            raise v.ParameterError(
                f"C [1/s] must be > 0 on at least one joint for tacit learning, got {gains.C}"
            )


def controller_from_description(data: Mapping[str, Any]) -> TaskSpaceController:
    """Rebuild a built-in controller from :meth:`TaskSpaceController.describe` output."""
    if data.get("kind") != TaskSpaceController.kind:
        raise v.ParameterError(f"controller kind must be 'task_space', got {data.get('kind')!r}")
    gains = TaskSpaceGains.from_dict(data["gains"])
    cls = TacitLearningController if data["learning"] else FeedbackController
    return cls(gains)
