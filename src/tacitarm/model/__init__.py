"""The plant's rigid-body model: the one numpy statement of the chain's dynamics.

:mod:`tacitarm.model.dynamics` holds the lumped constants, the mass matrix
(armature included), the velocity-product, gravity and damping torques, the
inverse and forward dynamics and the mechanical energy, each for one state or
a batch. It sits beside :mod:`tacitarm.arm` and imports nothing of tacitarm
but :mod:`tacitarm.arm` and :mod:`tacitarm._validation`. It is on the model
side of the controller wall: controllers never import it.
"""

from tacitarm.model.dynamics import (
    LumpedParams,
    bias_torque,
    damping_torque,
    forward_dynamics,
    gravity_torque,
    inverse_dynamics,
    lumped,
    mass_matrix,
    mechanical_energy,
)

__all__ = [
    "LumpedParams",
    "bias_torque",
    "damping_torque",
    "forward_dynamics",
    "gravity_torque",
    "inverse_dynamics",
    "lumped",
    "mass_matrix",
    "mechanical_energy",
]
