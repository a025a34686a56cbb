"""The simulation loop and its result."""

from tacitarm.result import SimulationDiverged, SimulationResult
from tacitarm.simulation.batch import BatchResult, Run, simulate_batch
from tacitarm.simulation.simulate import SimulationSettings, simulate

__all__ = [
    "BatchResult",
    "Run",
    "SimulationDiverged",
    "SimulationResult",
    "SimulationSettings",
    "simulate",
    "simulate_batch",
]
