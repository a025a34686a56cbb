"""The task contract: where the target is at each instant, and how a run is cut into segments.

A task gives the target's position [m], velocity [m/s] and acceleration
[m/s^2] at time t, in numpy (:meth:`Task.evaluate`, for the Python loop and
for analysis) and as a compiled kernel (:meth:`Task.kernel`, see
:mod:`tacitarm.kernel`). It also cuts a run into *segments*, the units of the
per-segment metrics: reaching cycles for a periodic task
(``segment_kind = "cycle"``), trials for a task whose target jumps to a new
place (``segment_kind = "trial"``). Tasks register under a kind, so that a
result can be saved and rebuilt (:func:`task_from_dict`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from tacitarm import _validation as v
from tacitarm._registry import Registry
from tacitarm.kernel import Kernel

__all__ = ["TASKS", "Task", "task_class", "task_from_dict"]

#: The tasks: each registers in its own file with its parameter schema. The factory
#: takes the checked parameters as keywords and returns the :class:`Task`; ``cls``
#: (meta) is the class whose ``kind`` :func:`task_from_dict` rebuilds.
TASKS: Registry[Task] = Registry("task")


def task_class(kind: str) -> type[Task]:
    """The task class whose :attr:`Task.kind` is ``kind`` (as saved by :meth:`Task.to_dict`)."""
    classes = {}
    for name in TASKS.names():
        cls = TASKS.get(name).meta.get("cls")
        if cls is not None:
            classes[cls.kind] = cls
    if kind not in classes:
        raise v.ParameterError(f"task kind must be one of {sorted(classes)}, got {kind!r}")
    return classes[kind]


def task_from_dict(data: Mapping[str, Any]) -> Task:
    """Rebuild a task from :meth:`Task.to_dict` output; unknown kinds and keys raise.

    A mapping without ``kind`` is read as a line task (results saved before
    tasks carried their kind).
    """
    data = dict(data)
    kind = data.pop("kind", "line")
    return task_class(kind).from_dict(data)


class Task(ABC):
    """Base class of tasks (frozen dataclasses in practice).

    Attributes
    ----------
    kind : str
        Registry name.
    segment_kind : {"cycle", "trial"}
        What a segment of the metrics is.
    """

    kind: ClassVar[str]
    segment_kind: ClassVar[str] = "cycle"
    name: str

    @abstractmethod
    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Target position [m], velocity [m/s] and acceleration [m/s^2] at ``t`` [s].

        Each of shape ``(..., 2)`` for ``t`` of shape ``(...)``.
        """

    def target(self, t) -> np.ndarray:
        """Target position(s) [m], shape ``(..., 2)``, at time(s) ``t`` [s]."""
        return self.evaluate(t)[0]

    @abstractmethod
    def kernel(self, dt: float) -> Kernel:
        """The compiled target for step ``dt`` [s] (task signature of :mod:`tacitarm.kernel`)."""

    @abstractmethod
    def segment_bounds(self, n_steps: int, dt: float) -> np.ndarray:
        """Complete segments of a run of ``n_steps`` steps of ``dt`` [s].

        Returns an int array of shape ``(K, 2)``: the first step and one past the
        last step of each segment, in order. The compiled kernel's segment index
        of step ``j`` must be ``k`` for the steps of row ``k`` (a test checks it).
        """

    @property
    @abstractmethod
    def period(self) -> float:
        """Length of one segment (cycle or trial) [s]."""

    def natural_duration(self) -> float | None:
        """The run length the task itself implies [s] (all its trials), or ``None``.

        A periodic task (a cycle repeated for ever) has none; a run of it lasts
        what the experiment says (the paper's 70 s by default).
        """
        return None

    @abstractmethod
    def max_distance(self) -> float:
        """Largest distance of the target from the origin (the shoulder) [m]."""

    @abstractmethod
    def extent(self) -> float:
        """Largest distance between two target positions [m] (the size of the task)."""

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready values, with ``kind``."""
        return {"kind": self.kind, **v.to_mapping(self)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Task:
        """Build from :meth:`to_dict` output; unknown keys raise."""
        data = dict(data)
        kind = data.pop("kind", cls.kind)
        if kind != cls.kind:
            raise v.ParameterError(f"task kind must be {cls.kind!r}, got {kind!r}")
        return v.from_mapping(cls, data)
