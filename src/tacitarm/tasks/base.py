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
from tacitarm.kernel import Kernel

__all__ = ["TASK_KINDS", "Task", "register_task", "task_from_dict"]

TASK_KINDS: dict[str, type[Task]] = {}


def register_task(cls: type[Task]) -> type[Task]:
    """Class decorator: register a task class under its ``kind``."""
    if cls.kind in TASK_KINDS and TASK_KINDS[cls.kind] is not cls:
        raise ValueError(f"task kind {cls.kind!r} is already registered")
    TASK_KINDS[cls.kind] = cls
    return cls


def task_from_dict(data: Mapping[str, Any]) -> Task:
    """Rebuild a task from :meth:`Task.to_dict` output; unknown kinds and keys raise.

    A mapping without ``kind`` is read as a line task (results saved before
    tasks carried their kind).
    """
    data = dict(data)
    kind = data.pop("kind", "line")
    if kind not in TASK_KINDS:
        raise v.ParameterError(f"task kind must be one of {sorted(TASK_KINDS)}, got {kind!r}")
    return TASK_KINDS[kind].from_dict(data)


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
