"""The simulation loop and its result."""

from tacitarm.result import SimulationDiverged, SimulationResult
from tacitarm.simulation.batch import BatchResult, Run, simulate_batch
from tacitarm.simulation.session import Session, SessionStep
from tacitarm.simulation.simulate import SimulationSettings, simulate

__all__ = [
    "BatchResult",
    "Run",
    "Session",
    "SessionStep",
    "SimulationDiverged",
    "SimulationResult",
    "SimulationSettings",
    "simulate",
    "simulate_batch",
]
