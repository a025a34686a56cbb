"""tacitarm: tacit learning for redundant multijoint arms.

A reference implementation of Hayashibe & Shimoda (2014), "Synergetic motor
control paradigm for optimizing energy efficiency of multijoint reaching via
tacit learning", with a compiled physics engine and blind controllers.
"""

from tacitarm._validation import ParameterError, TacitarmWarning
from tacitarm._version import __version__
from tacitarm.arm import ArmParams, Segment, de_leva_arm
from tacitarm.controllers import (
    Controller,
    ControlOutput,
    FeedbackController,
    Observation,
    TacitLearningController,
    TaskSpaceGains,
)
from tacitarm.engines.fields import ForceField, VelocityField
from tacitarm.kernel import Kernel
from tacitarm.metrics import cycle_metrics
from tacitarm.simulation import (
    BatchResult,
    Run,
    SimulationDiverged,
    SimulationResult,
    simulate,
    simulate_batch,
)
from tacitarm.tasks import CentreOutTask, LineTask, Task, multidirectional


__all__ = [
    "ArmParams",
    "BatchResult",
    "CentreOutTask",
    "ControlOutput",
    "Controller",
    "FeedbackController",
    "ForceField",
    "Kernel",
    "LineTask",
    "Observation",
    "ParameterError",
    "Run",
    "Segment",
    "SimulationDiverged",
    "SimulationResult",
    "TacitLearningController",
    "TacitarmWarning",
    "Task",
    "TaskSpaceGains",
    "VelocityField",
    "__version__",
    "cycle_metrics",
    "de_leva_arm",
    "multidirectional",
    "simulate",
    "simulate_batch",
]
