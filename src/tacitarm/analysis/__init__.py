"""Analyses of the closed loop beside the simulations: Floquet multipliers of its orbit."""

from tacitarm.analysis.floquet import FloquetResult, LoopSystem, arm_floquet, floquet_batch

__all__ = ["FloquetResult", "LoopSystem", "arm_floquet", "floquet_batch"]
