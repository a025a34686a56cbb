"""Controllers, blind to the dynamics: they see an :class:`Observation` and return torques."""

from tacitarm.controllers.base import Controller, ControlOutput, Observation
from tacitarm.controllers.feedback import (
    FeedbackController,
    TacitLearningController,
    TaskSpaceController,
    TaskSpaceGains,
)
from tacitarm.controllers.fel import DesiredTrajectory, FELController, FELGains

__all__ = [
    "ControlOutput",
    "Controller",
    "DesiredTrajectory",
    "FELController",
    "FELGains",
    "FeedbackController",
    "Observation",
    "TacitLearningController",
    "TaskSpaceController",
    "TaskSpaceGains",
]
