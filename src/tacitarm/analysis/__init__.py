"""Analyses of the closed loop beside the simulations, on the model side of the wall.

Floquet multipliers of the periodic orbit (:mod:`.floquet`) and the split of
each joint's torque into net, interaction, gravitational and muscle torque
(:mod:`.torques`).
"""

from tacitarm.analysis.floquet import FloquetResult, LoopSystem, arm_floquet, floquet_batch
from tacitarm.analysis.torques import (
    Compensation,
    TorqueDecomposition,
    decompose_torques,
    interaction_compensation,
    last_cycle_rows,
)

__all__ = [
    "Compensation",
    "FloquetResult",
    "LoopSystem",
    "TorqueDecomposition",
    "arm_floquet",
    "decompose_torques",
    "floquet_batch",
    "interaction_compensation",
    "last_cycle_rows",
]
