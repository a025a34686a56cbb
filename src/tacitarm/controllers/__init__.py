"""Controllers, blind to the dynamics: they see an :class:`Observation` and return torques."""

from tacitarm.controllers.base import Controller, ControlOutput, Observation
from tacitarm.controllers.feedback import (
    FeedbackController,
    TacitLearningController,
    TaskSpaceController,
    TaskSpaceGains,
)

__all__ = [
    "ControlOutput",
    "Controller",
    "FeedbackController",
    "Observation",
    "TacitLearningController",
    "TaskSpaceController",
    "TaskSpaceGains",
]
