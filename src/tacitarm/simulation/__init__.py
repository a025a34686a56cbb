"""The simulation loop and its result."""

from tacitarm.simulation.result import SimulationDiverged, SimulationResult
from tacitarm.simulation.simulate import SimulationSettings, simulate

__all__ = ["SimulationDiverged", "SimulationResult", "SimulationSettings", "simulate"]
