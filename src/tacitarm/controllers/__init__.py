"""Controllers, blind to the dynamics: they see an :class:`Observation` and return torques."""

from tacitarm.controllers.base import CONTROLLERS, Controller, ControlOutput, Observation
from tacitarm.controllers.external import ExternalTorque
from tacitarm.controllers.feedback import (
    FeedbackController,
    TacitLearningController,
    TaskSpaceController,
    TaskSpaceGains,
)
from tacitarm.controllers.fel import DesiredTrajectory, FELController, FELGains
from tacitarm.controllers.fel_state import DesiredTable, StateFELController, StateFELGains

__all__ = [
    "CONTROLLERS",
    "ControlOutput",
    "Controller",
    "DesiredTable",
    "DesiredTrajectory",
    "ExternalTorque",
    "FELController",
    "FELGains",
    "FeedbackController",
    "Observation",
    "StateFELController",
    "StateFELGains",
    "TacitLearningController",
    "TaskSpaceController",
    "TaskSpaceGains",
]
