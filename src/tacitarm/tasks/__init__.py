"""Reaching tasks: where the target is at each instant (see :mod:`tacitarm.tasks.base`)."""

from tacitarm.tasks.base import TASK_KINDS, Task, register_task, task_from_dict
from tacitarm.tasks.centre_out import CentreOutTask
from tacitarm.tasks.line import LineTask, multidirectional

__all__ = [
    "TASK_KINDS",
    "CentreOutTask",
    "LineTask",
    "Task",
    "multidirectional",
    "register_task",
    "task_from_dict",
]
