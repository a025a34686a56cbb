"""Force fields: forces the environment applies to the hand, unseen by the controller.

A field is part of the plant's world. The simulation loop asks it, each step,
for the joint torques of the force it applies at the endpoint, adds them to
the controller's torque for the engine, and records only the controller's
torque: the controller cannot sense the field except through its effect on
the motion. The force is evaluated at the start of each step from the state
there and held over the step, like the controller's torque, on every engine
and integrator.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numba import njit

from tacitarm import _validation as v
from tacitarm._registry import Param, Registry
from tacitarm.kernel import Kernel

__all__ = [
    "FIELDS",
    "ForceField",
    "ScheduledField",
    "VelocityField",
    "field_from_dict",
]

#: The force fields an experiment file may name: each registers with its parameter
#: schema; the factory takes the checked parameters as keywords and returns a
#: :class:`ForceField` or ``None`` (no field); ``cls`` (meta) is the class whose
#: ``kind`` :func:`field_from_dict` rebuilds.
FIELDS: Registry[ForceField | None] = Registry("field")


class ForceField(ABC):
    """Base class of force fields (see :mod:`tacitarm.kernel` for the kernel signature)."""

    kind: ClassVar[str]

    @abstractmethod
    def joint_torque(self, t: float, q, qd, endpoint, jacobian) -> np.ndarray:
        """Joint torques [N m] of the field at one instant (numpy, for the Python loop)."""

    @abstractmethod
    def kernel(self) -> Kernel:
        """The compiled field."""

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready values, with ``kind``."""
        return {"kind": self.kind, **v.to_mapping(self)}


def field_from_dict(data: Mapping[str, Any] | None) -> ForceField | None:
    """Rebuild a field from :meth:`ForceField.to_dict` output (``None`` stays ``None``)."""
    if data is None:
        return None
    data = dict(data)
    kind = data.pop("kind", None)
    classes = {}
    for name in FIELDS.names():
        cls = FIELDS.get(name).meta.get("cls")
        if cls is not None:
            classes[cls.kind] = cls
    if kind not in classes:
        raise v.ParameterError(f"field kind must be one of {sorted(classes)}, got {kind!r}")
    return v.from_mapping(classes[kind], data)


@njit(nogil=True, error_model="numpy", inline="always")
def velocity_field_torque(n, t, q, qd, p, jac, params, state, tau_ext):
    """``tau_ext = J^T B_f (J qd)``: the joint torques of ``F = B_f v`` at the hand.

    ``params = (B_f,)`` with ``B_f`` of shape ``(2, 2)`` [N s/m].
    """  # pragma: no cover - compiled
    Bf = params[0]
    vx = 0.0
    vy = 0.0
    for i in range(n):
        vx += jac[0, i] * qd[i]
        vy += jac[1, i] * qd[i]
    fx = Bf[0, 0] * vx + Bf[0, 1] * vy
    fy = Bf[1, 0] * vx + Bf[1, 1] * vy
    for i in range(n):
        tau_ext[i] = jac[0, i] * fx + jac[1, i] * fy


@dataclass(frozen=True)
class VelocityField(ForceField):
    """A velocity-dependent force at the hand, ``F = B_f v`` [N].

    Parameters
    ----------
    B : 2x2 nested sequence of float
        The field matrix [N s/m]. ``VelocityField.curl(13.0)`` gives the curl
        field ``[[0, b], [-b, 0]]`` of Shadmehr and Mussa-Ivaldi (1994) (they
        used 13 N s/m on the human arm; at the paper's 30 % masses a smaller
        value is proportionate).
    """

    B: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 0.0), (0.0, 0.0))

    kind: ClassVar[str] = "velocity"

    def __post_init__(self) -> None:
        try:
            rows = tuple(tuple(row) for row in self.B)
        except TypeError:
            raise v.ParameterError(f"B [N s/m] must be a 2x2 matrix, got {self.B!r}") from None
        if len(rows) != 2 or any(len(row) != 2 for row in rows):
            raise v.ParameterError(f"B [N s/m] must be a 2x2 matrix, got {self.B!r}")
        object.__setattr__(
            self,
            "B",
            tuple(
                tuple(v.real(f"B[{i}][{k}] [N s/m]", x) for k, x in enumerate(row))
                for i, row in enumerate(rows)
            ),
        )

    @classmethod
    def curl(cls, b: float) -> VelocityField:
        """The curl field ``[[0, b], [-b, 0]]`` [N s/m] (clockwise for ``b > 0``)."""
        b = v.real("b [N s/m]", b)
        return cls(((0.0, b), (-b, 0.0)))

    def joint_torque(self, t, q, qd, endpoint, jacobian) -> np.ndarray:
        jac = np.asarray(jacobian)
        vel = jac @ np.asarray(qd)
        return jac.T @ (np.array(self.B) @ vel)

    def kernel(self) -> Kernel:
        return Kernel(velocity_field_torque, (np.array(self.B, dtype=float),))


@njit(nogil=True, error_model="numpy", inline="always")
def scheduled_velocity_field_torque(n, t, q, qd, p, jac, params, state, tau_ext):
    """``velocity_field_torque`` scaled by the schedule's gain for the current trial.

    ``params = (B_f, gains, trial_duration)``; ``gains[k]`` multiplies the
    field in trial ``k = floor(t / trial_duration + 1e-9)`` (0 switches it off,
    as in a catch trial); after the last trial the field is off.
    """  # pragma: no cover - compiled
    Bf, gains, T = params
    trial = math.floor(t / T + 1e-9)
    g = gains[trial] if trial < gains.shape[0] else 0.0
    vx = 0.0
    vy = 0.0
    for i in range(n):
        vx += jac[0, i] * qd[i]
        vy += jac[1, i] * qd[i]
    fx = g * (Bf[0, 0] * vx + Bf[0, 1] * vy)
    fy = g * (Bf[1, 0] * vx + Bf[1, 1] * vy)
    for i in range(n):
        tau_ext[i] = jac[0, i] * fx + jac[1, i] * fy


@dataclass(frozen=True)
class ScheduledField(ForceField):
    """A velocity field switched per trial: the protocol of a force-field experiment.

    Parameters
    ----------
    B : 2x2 nested sequence of float
        The field matrix [N s/m] when on (see :class:`VelocityField`).
    gains : sequence of float
        The field's gain in each trial (1 on, 0 off, e.g. a catch trial); after
        the last entry the field is off.
    trial_duration : float
        Duration of a trial [s] (the task's; a whole number of steps).
    """

    B: tuple[tuple[float, float], tuple[float, float]] = ((0.0, 0.0), (0.0, 0.0))
    gains: tuple[float, ...] = ()
    trial_duration: float = 2.0

    kind: ClassVar[str] = "scheduled_velocity"

    def __post_init__(self) -> None:
        object.__setattr__(self, "B", VelocityField(self.B).B)
        gains = v.vector("gains [-]", self.gains) if len(self.gains) else ()
        object.__setattr__(self, "gains", gains)
        object.__setattr__(
            self,
            "trial_duration",
            v.real("trial_duration [s]", self.trial_duration, positive=True),
        )

    def gain_at(self, t: float) -> float:
        """The schedule's gain at time ``t`` [s] (the kernel's formula)."""
        k = math.floor(t / self.trial_duration + 1e-9)
        return self.gains[k] if 0 <= k < len(self.gains) else 0.0

    def joint_torque(self, t, q, qd, endpoint, jacobian) -> np.ndarray:
        jac = np.asarray(jacobian)
        return self.gain_at(t) * (jac.T @ (np.array(self.B) @ (jac @ np.asarray(qd))))

    def kernel(self) -> Kernel:
        """``params = (B_f, gains, trial_duration)``."""
        gains = np.array(self.gains if self.gains else (0.0,), dtype=float)
        return Kernel(
            scheduled_velocity_field_torque,
            (np.array(self.B, dtype=float), gains, float(self.trial_duration)),
        )


def _no_field() -> None:
    return None


FIELDS.register("none", _no_field, description="no force at the hand", summary=lambda f: "")
FIELDS.register(
    "curl",
    VelocityField.curl,
    params=(Param("b", "real", "N s/m", doc="curl gain: F = b (vy, -vx)"),),
    description="a curl field F = b (vy, -vx) at the hand",
    cls=VelocityField,
    summary=lambda f: f"curl field b {f['b']:g} N s/m",
)


def _matrix_field(B: list[list[float]]) -> VelocityField:
    return VelocityField(tuple(tuple(r) for r in B))


FIELDS.register(
    "matrix",
    _matrix_field,
    params=(Param("B", "matrix2", "N s/m", doc="F = B v at the hand"),),
    description="a velocity field F = B v at the hand",
    cls=VelocityField,
    summary=lambda f: f"velocity field B {f['B']} N s/m",
)


def _scheduled_field(B: list[list[float]], gains: list[float], trial_duration_s: float):
    return ScheduledField(tuple(tuple(r) for r in B), tuple(gains), trial_duration_s)


FIELDS.register(
    "scheduled",
    _scheduled_field,
    params=(
        Param("B", "matrix2", "N s/m", doc="the field when on"),
        Param("gains", "list", "", doc="the field's gain in each trial (1 on, 0 off)"),
        Param("trial_duration_s", "real", "s", positive=True),
    ),
    description="a velocity field switched per trial (the protocol of a force-field study)",
    cls=ScheduledField,
)
