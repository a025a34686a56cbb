"""tacitarm: tacit learning for redundant multijoint arms.

A reference implementation of Hayashibe & Shimoda (2014), "Synergetic motor
control paradigm for optimizing energy efficiency of multijoint reaching via
tacit learning", with a compiled physics engine and blind controllers.

The names here are the public API: the arm, the controllers, tasks, force
fields and engines with their registries, the one description of a run
(:class:`RunSpec`), the simulation and its results, the per-cycle metrics,
and the paper's setup (:mod:`tacitarm.paper`).
"""

from tacitarm._registry import Param
from tacitarm._validation import MachineError, ParameterError, TacitarmWarning
from tacitarm._version import __version__
from tacitarm.arm import ArmParams, Segment, de_leva_arm
from tacitarm.controllers import (
    CONTROLLERS,
    Controller,
    ControlOutput,
    DesiredTable,
    DesiredTrajectory,
    ExternalTorque,
    FeedbackController,
    FELController,
    FELGains,
    Observation,
    StateFELController,
    StateFELGains,
    TacitLearningController,
    TaskSpaceController,
    TaskSpaceGains,
)
from tacitarm.engines import ENGINES, Engine, MujocoEngine, NativeEngine
from tacitarm.engines.fields import FIELDS, ForceField, ScheduledField, VelocityField
from tacitarm.kernel import Kernel
from tacitarm.metrics import cycle_metrics
from tacitarm.paper import START_POSTURE, paper_arm, paper_gains, paper_task, scenario
from tacitarm.result import SimulationDiverged, SimulationResult
from tacitarm.simulation import BatchResult, Run, Session, SessionStep, simulate, simulate_batch
from tacitarm.spec import RunSpec, load_experiment
from tacitarm.tasks import TASKS, CentreOutTask, LineTask, Task, multidirectional

__all__ = [
    "CONTROLLERS",
    "ENGINES",
    "FIELDS",
    "START_POSTURE",
    "TASKS",
    "ArmParams",
    "BatchResult",
    "CentreOutTask",
    "ControlOutput",
    "Controller",
    "DesiredTable",
    "DesiredTrajectory",
    "Engine",
    "ExternalTorque",
    "FELController",
    "FELGains",
    "FeedbackController",
    "ForceField",
    "Kernel",
    "LineTask",
    "MachineError",
    "MujocoEngine",
    "NativeEngine",
    "Observation",
    "Param",
    "ParameterError",
    "Run",
    "RunSpec",
    "ScheduledField",
    "Segment",
    "Session",
    "SessionStep",
    "SimulationDiverged",
    "SimulationResult",
    "StateFELController",
    "StateFELGains",
    "TacitLearningController",
    "TacitarmWarning",
    "Task",
    "TaskSpaceController",
    "TaskSpaceGains",
    "VelocityField",
    "__version__",
    "cycle_metrics",
    "de_leva_arm",
    "load_experiment",
    "multidirectional",
    "paper_arm",
    "paper_gains",
    "paper_task",
    "scenario",
    "simulate",
    "simulate_batch",
]
