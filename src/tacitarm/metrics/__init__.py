"""Per-cycle metrics, pure functions of simulation results."""

from tacitarm.metrics.cycles import ENERGY_READINGS, CycleMetrics, cycle_metrics, energy_per_cycle

__all__ = ["ENERGY_READINGS", "CycleMetrics", "cycle_metrics", "energy_per_cycle"]
