"""Reaching tasks: where the target is at each instant (see :mod:`tacitarm.tasks.base`)."""

from tacitarm.tasks.base import TASKS, Task, task_class, task_from_dict
from tacitarm.tasks.centre_out import CentreOutTask
from tacitarm.tasks.line import LineTask, multidirectional

__all__ = [
    "TASKS",
    "CentreOutTask",
    "LineTask",
    "Task",
    "multidirectional",
    "task_class",
    "task_from_dict",
]
