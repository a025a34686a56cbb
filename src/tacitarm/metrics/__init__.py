"""Per-cycle (or per-trial) metrics, pure functions of simulation results."""

from tacitarm.metrics.cycles import (
    ENERGY_READINGS,
    CycleMetrics,
    accumulators,
    cycle_metrics,
    energy_per_cycle,
    metrics_from_accumulators,
)

__all__ = [
    "ENERGY_READINGS",
    "CycleMetrics",
    "accumulators",
    "cycle_metrics",
    "energy_per_cycle",
    "metrics_from_accumulators",
]
