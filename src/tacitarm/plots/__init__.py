"""Plots (matplotlib). Every function takes ``ax=`` and returns what it drew."""

from tacitarm.plots.figures import (
    plot_cycle_metrics,
    plot_endpoint_trajectory,
    plot_feedback_integral,
    plot_joint_pair,
    plot_phase_portrait,
    time_colormap,
)

__all__ = [
    "plot_cycle_metrics",
    "plot_endpoint_trajectory",
    "plot_feedback_integral",
    "plot_joint_pair",
    "plot_phase_portrait",
    "time_colormap",
]
