"""The plant model, handed explicitly to the model-based tools.

Only the optimal control and the model-based baseline controllers hold a
:class:`PlantModel`; the model-free controllers never see one. Its methods are
those of :mod:`tacitarm.model.dynamics`, for one state or a batch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tacitarm import _validation as v
from tacitarm.arm.model import ArmParams
from tacitarm.model import dynamics

__all__ = ["PlantModel"]


@dataclass(frozen=True)
class PlantModel:
    """Exact rigid-body model of an arm (the knowledge tacit learning does without).

    Parameters
    ----------
    arm : ArmParams
        The arm whose dynamics the model describes.
    """

    arm: ArmParams

    def __post_init__(self) -> None:
        if not isinstance(self.arm, ArmParams):
            raise v.ParameterError(f"arm must be an ArmParams, got {type(self.arm).__name__}")

    def mass_matrix(self, q) -> np.ndarray:
        """``M(q)`` [kg m^2]."""
        return dynamics.mass_matrix(self.arm, q)

    def bias(self, q, qd) -> np.ndarray:
        """Coriolis and centrifugal torque ``C(q, qd) qd`` [N m]."""
        return dynamics.bias_torque(self.arm, q, qd)

    def gravity(self, q) -> np.ndarray:
        """Gravity torque ``g(q)`` [N m]."""
        return dynamics.gravity_torque(self.arm, q)

    def inverse_dynamics(self, q, qd, qdd) -> np.ndarray:
        """Torque [N m] for accelerations ``qdd`` [rad/s^2]."""
        return dynamics.inverse_dynamics(self.arm, q, qd, qdd)
