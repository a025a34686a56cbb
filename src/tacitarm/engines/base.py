"""The interface every physics engine implements.

An engine owns the plant: it is built from an :class:`~tacitarm.arm.ArmParams`,
a step ``dt`` [s] and a named integrator, holds the joint state, and advances
it one step under a joint torque held constant over the step. Controllers and
tasks never touch an engine; the simulation loop does.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

from tacitarm import _validation as v
from tacitarm._registry import Registry
from tacitarm.arm.model import ArmParams
from tacitarm.kernel import Kernel

__all__ = ["ENGINES", "Engine"]

#: The physics engines, by name. Each registers its :class:`Engine` subclass in its
#: own file; meta ``costs`` maps each of its integrators to the cost of one arm step
#: relative to the native engine's semi-implicit Euler step (measured; the sweeps'
#: ``--dry-run`` estimate reads it).
ENGINES: Registry[type[Engine]] = Registry("engine")


class Engine(ABC):
    """Abstract physics engine.

    Parameters
    ----------
    arm : ArmParams
        The plant.
    dt : float
        Integration step [s], > 0.
    integrator : str
        One of the engine's :attr:`integrators`.
    """

    name: ClassVar[str]
    integrators: ClassVar[tuple[str, ...]]
    #: Whether runs of this engine may step on several threads at once; an engine
    #: whose step uses state global to its library says False, and its runs then
    #: step one after another (see the ODE engine's quick stepper).
    thread_safe: bool = True

    def __init__(self, arm: ArmParams, dt: float, integrator: str) -> None:
        if not isinstance(arm, ArmParams):
            raise v.ParameterError(f"arm must be an ArmParams, got {type(arm).__name__}")
        self.arm = arm
        self.dt = v.real("dt [s]", dt, positive=True)
        self.integrator = v.choice("integrator", integrator, self.integrators)

    @abstractmethod
    def reset(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Set the joint angles ``q`` [rad] and velocities ``qd`` [rad/s]."""

    @abstractmethod
    def step(self, tau: np.ndarray) -> None:
        """Advance one step ``dt`` [s] under joint torques ``tau`` [N m]."""

    def kernel(self) -> Kernel | None:
        """The compiled step (engine signature of :mod:`tacitarm.kernel`), or ``None``.

        The loop calls :meth:`reset` with the initial state before a compiled
        run and :meth:`sync` with the final state after it. An engine without a
        kernel runs on the plain-Python loop.
        """
        return None

    def sync(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Take the state the compiled loop ended with (default: :meth:`reset`)."""
        self.reset(q, qd)

    @property
    @abstractmethod
    def q(self) -> np.ndarray:
        """Joint angles [rad] (a copy)."""

    @property
    @abstractmethod
    def qd(self) -> np.ndarray:
        """Joint velocities [rad/s] (a copy)."""

    def _check_state(self, name: str, value) -> np.ndarray:
        return v.array(f"{name}", value, (self.arm.n_joints,)).copy()
