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

import dataclasses
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from tacitarm import _validation as v
from tacitarm._registry import Registry
from tacitarm.kernel import Kernel

__all__ = ["CONTROLLERS", "ControlOutput", "Controller", "Observation", "runs_own_kernel"]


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
    target_velocity : ndarray, shape (2,)
        Target velocity [m/s].
    target_acceleration : ndarray, shape (2,)
        Target acceleration [m/s^2].
    """

    t: float
    q: np.ndarray
    qd: np.ndarray
    endpoint: np.ndarray
    target: np.ndarray
    jacobian: np.ndarray
    dt: float
    target_velocity: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))
    target_acceleration: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))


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

    def kernel(self) -> Kernel | None:
        """The compiled pieces of this controller, or ``None`` to run on the Python loop.

        Return a :class:`tacitarm.kernel.Kernel` whose ``fn`` follows the
        controller signature of :mod:`tacitarm.kernel` and implements the same
        law as :meth:`compute`, whose ``state`` holds the current learned state
        (copies) and whose ``state_names`` name it as :meth:`get_state` does.
        """
        return None

    def get_state(self) -> dict[str, np.ndarray]:
        """The learned state by name (copies); empty for a controller without state."""
        return {}

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        """Set the learned state from :meth:`get_state` output (used to continue a run).

        The default accepts only an empty state.
        """
        if state:
            raise v.ParameterError(
                f"{type(self).__name__} has no learned state, got {sorted(state)}"
            )

    def describe(self) -> dict:
        """What is stored with a result: the class; subclasses add their parameters."""
        cls = type(self)
        return {"kind": "python", "class": f"{cls.__module__}.{cls.__qualname__}"}


def runs_own_kernel(controller: Controller) -> bool:
    """Whether ``controller``'s kernel implements its own :meth:`~Controller.compute`.

    False when the class that defines ``compute`` is more derived than the one
    that defines ``kernel`` (a subclass changed the law but not its kernel), or
    when ``kernel()`` returns ``None``.
    """
    mro = type(controller).__mro__
    k_owner = next(c for c in mro if "kernel" in c.__dict__)
    c_owner = next(c for c in mro if "compute" in c.__dict__)
    if k_owner is Controller or not issubclass(k_owner, c_owner):
        return False
    return controller.kernel() is not None


#: The controllers an experiment file or the command line may name. Each registers
#: with its parameter schema (the keys of ``[run.gains]``); the factory takes the
#: checked parameters as keywords and returns a fresh :class:`Controller` (one per run).
#: The paper's three (``pd``, ``tacit``, ``high_gain_pd``) register in
#: :mod:`tacitarm.paper.setup`, with eq. 4's gains as defaults.
CONTROLLERS: Registry[Controller] = Registry("controller")
