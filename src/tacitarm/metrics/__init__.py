"""Per-cycle (or per-trial) metrics, pure functions of simulation results."""

from tacitarm.metrics.cycles import (
    ENERGY_READINGS,
    CycleMetrics,
    accumulators,
    cycle_metrics,
    energy_per_cycle,
    metrics_from_accumulators,
)
from tacitarm.metrics.synergy import SynergyMetrics, principal_components, synergy_metrics

__all__ = [
    "ENERGY_READINGS",
    "CycleMetrics",
    "SynergyMetrics",
    "accumulators",
    "cycle_metrics",
    "energy_per_cycle",
    "metrics_from_accumulators",
    "principal_components",
    "synergy_metrics",
]
