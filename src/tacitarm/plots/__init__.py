"""Plots (matplotlib). Every function takes ``ax=`` and returns what it drew."""

from tacitarm.plots.figures import (
    energy_unit,
    plot_cycle_metrics,
    plot_endpoint_trajectory,
    plot_feedback_integral,
    plot_feedback_integral_cycles,
    plot_joint_pair,
    plot_phase_portrait,
    time_colormap,
)

__all__ = [
    "energy_unit",
    "plot_cycle_metrics",
    "plot_endpoint_trajectory",
    "plot_feedback_integral",
    "plot_feedback_integral_cycles",
    "plot_joint_pair",
    "plot_phase_portrait",
    "time_colormap",
]
