"""Reaching tasks: where the target is at each instant."""

from tacitarm.tasks.line import LineTask, multidirectional

__all__ = ["LineTask", "multidirectional"]
