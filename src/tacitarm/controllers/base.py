"""The controller contract.

A controller sees only what a nervous system could: an :class:`Observation`
(time, joint angles and velocities, the endpoint and its Jacobian from
forward kinematics, and the target). It returns joint torques split into a
feedback and a feedforward part. Learned state is explicit (attributes ending
in ``_``) and :meth:`Controller.reset` clears it.

Nothing in this package imports the arm's physical model or an engine; a
test checks the imports.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = ["ControlOutput", "Controller", "Observation"]


@dataclass(frozen=True)
class Observation:
    """What the controller may sense at one instant.

    Attributes
    ----------
    t : float
        Time [s].
    q : ndarray, shape (n,)
        Joint angles [rad].
    qd : ndarray, shape (n,)
        Joint angular velocities [rad/s].
    endpoint : ndarray, shape (2,)
        Endpoint position from forward kinematics [m].
    target : ndarray, shape (2,)
        Target position [m].
    jacobian : ndarray, shape (2, n)
        Kinematic endpoint Jacobian [m/rad].
    dt : float
        Control period [s] (one simulation step).
    """

    t: float
    q: np.ndarray
    qd: np.ndarray
    endpoint: np.ndarray
    target: np.ndarray
    jacobian: np.ndarray
    dt: float


class ControlOutput(NamedTuple):
    """Joint torques of one control step.

    Attributes
    ----------
    feedback : ndarray, shape (n,)
        Feedback torque [N m].
    feedforward : ndarray, shape (n,)
        Feedforward torque [N m]; the applied torque is the sum.
    """

    feedback: np.ndarray
    feedforward: np.ndarray


class Controller(ABC):
    """Base class of controllers.

    Subclass it and implement :meth:`compute` (and :meth:`reset` when the
    controller learns) to run your own controller in plain Python; the
    simulation calls :meth:`reset` once and then :meth:`compute` once per step.
    """

    #: Number of joints the controller is built for, or ``None`` for any.
    n_joints: int | None = None

    def reset(self) -> None:  # noqa: B027 - a controller without state needs no reset
        """Clear learned state. The default does nothing."""

    @abstractmethod
    def compute(self, obs: Observation) -> ControlOutput:
        """Return the feedback and feedforward torques [N m] for ``obs``."""
