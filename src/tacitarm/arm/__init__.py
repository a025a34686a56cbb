"""The arm: physical model, anthropometry and kinematics."""

from tacitarm.arm.anthropometry import DE_LEVA, de_leva_arm, link_counts
from tacitarm.arm.kinematics import endpoint, jacobian, joint_positions
from tacitarm.arm.model import ArmParams, Segment

__all__ = [
    "DE_LEVA",
    "ArmParams",
    "Segment",
    "de_leva_arm",
    "endpoint",
    "jacobian",
    "joint_positions",
    "link_counts",
]
