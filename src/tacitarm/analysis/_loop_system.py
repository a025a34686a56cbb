"""The closed loop whose return map :mod:`tacitarm.analysis.floquet` studies."""

from __future__ import annotations

from dataclasses import dataclass

from tacitarm import _validation as v
from tacitarm.arm.model import ArmParams
from tacitarm.controllers.feedback import (
    FeedbackController,
    TacitLearningController,
    TaskSpaceGains,
)
from tacitarm.tasks.base import Task

__all__ = ["LoopSystem"]


@dataclass(frozen=True)
class LoopSystem:
    """One closed loop whose return map is studied.

    Parameters
    ----------
    arm : ArmParams
        The plant.
    gains : TaskSpaceGains
        The task-space gains (eq. 1 and 2).
    task : Task
        A periodic task with a ``period`` [s] (a :class:`~tacitarm.LineTask`).
    learning : bool
        Tacit learning (eq. 2; the integral is part of the state) or feedback (eq. 1).
    dt : float
        Step [s]; must divide the period.
    integrator : str
        ``"semi_implicit_euler"`` or ``"rk4"``.
    max_speed : float
        A joint faster than this [rad/s] stops a run (its map value is NaN).
    """

    arm: ArmParams
    gains: TaskSpaceGains
    task: Task
    learning: bool = True
    dt: float = 1e-3
    integrator: str = "semi_implicit_euler"
    max_speed: float = 1000.0

    def __post_init__(self) -> None:
        if not isinstance(self.arm, ArmParams):
            raise v.ParameterError(f"arm must be an ArmParams, got {type(self.arm).__name__}")
        if not isinstance(self.gains, TaskSpaceGains):
            raise v.ParameterError(
                f"gains must be a TaskSpaceGains, got {type(self.gains).__name__}"
            )
        if not isinstance(self.task, Task):
            raise v.ParameterError(f"task must be a tacitarm Task, got {type(self.task).__name__}")
        period = getattr(self.task, "period", None)
        if period is None:
            raise v.ParameterError(
                f"task must be periodic (have a period [s]), got {type(self.task).__name__}"
            )
        if self.gains.n_joints != self.arm.n_joints:
            raise v.ParameterError(
                f"gains are for {self.gains.n_joints} joints, the arm has {self.arm.n_joints}"
            )

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.arm.n_joints

    @property
    def n_state(self) -> int:
        """Dimension of the return map's state: ``3 n`` with the integral, else ``2 n``."""
        return 3 * self.n if self.learning else 2 * self.n

    @property
    def period(self) -> float:
        """The task's period [s]."""
        return float(self.task.period)

    def controller(self):
        """A fresh controller of this loop."""
        if self.learning:
            return TacitLearningController(self.gains)
        return FeedbackController(self.gains)

    def state_labels(self) -> tuple[str, ...]:
        """Names of the state components: ``q_<joint>``, ``qd_<joint>``, ``I_<joint>``."""
        names = self.arm.joint_names
        parts = ["q", "qd", "I"] if self.learning else ["q", "qd"]
        return tuple(f"{p}_{j}" for p in parts for j in names)
