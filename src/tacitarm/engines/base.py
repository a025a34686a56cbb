"""The interface every physics engine implements.

An engine owns the plant: it is built from an :class:`~tacitarm.arm.ArmParams`,
a step ``dt`` [s] and a named integrator, holds the joint state, and advances
it one step under a joint torque held constant over the step. Controllers and
tasks never touch an engine; the simulation loop does.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from tacitarm import _validation as v
from tacitarm._registry import Registry
from tacitarm.arm.model import ArmParams
from tacitarm.kernel import Kernel

__all__ = ["ENGINES", "Engine", "EngineChoice"]

#: The physics engines, by name. Each registers its :class:`Engine` subclass in its
#: own file; meta ``costs`` maps each of its integrators to the cost of one arm step
#: relative to the native engine's semi-implicit Euler step (measured; the sweeps'
#: ``--dry-run`` estimate reads it).
ENGINES: Registry[type[Engine]] = Registry("engine")


class EngineChoice(str):
    """An engine's name with the options it is built with: ``"ode"`` plus ``{"erp": 0.5}``.

    It is the name (a ``str`` equal to it, so that every check and grouping of
    ``Run.engine`` sees the engine it names) and carries the engine's options
    (:attr:`options`, checked by the engine's parameter schema) to where the
    engine is built: :func:`tacitarm.engines.engine_class` builds it with them.
    A :class:`tacitarm.Run` has one field for its engine, ``engine``; this is
    how a run's engine options travel in it. Make one with
    :func:`tacitarm.engines.configured`, which checks the options.

    Attributes
    ----------
    options : dict
        Keyword arguments of the engine's constructor (a copy is returned).
    """

    _options: dict[str, Any]

    def __new__(cls, name: str, options: Mapping[str, Any]) -> EngineChoice:
        out = super().__new__(cls, name)
        out._options = dict(options)
        return out

    @property
    def name(self) -> str:
        """The engine's registered name (a plain ``str``)."""
        return str.__str__(self)

    @property
    def options(self) -> dict[str, Any]:
        return dict(self._options)

    def __str__(self) -> str:  # str() of it keeps the options (validation calls str())
        return self

    def __repr__(self) -> str:
        opts = ", ".join(f"{k}={x!r}" for k, x in self._options.items())
        return f"EngineChoice({str.__repr__(self)}, {{{opts}}})" if opts else str.__repr__(self)

    def __reduce__(self):
        return (EngineChoice, (self.name, self._options))

    def __eq__(self, other: object) -> bool:
        return str.__eq__(self, other)

    def __hash__(self) -> int:
        return str.__hash__(self)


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
