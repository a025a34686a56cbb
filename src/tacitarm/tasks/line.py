"""The cyclic line target of eq. 3 and its tilted variants.

``r(t) = (p1 - p2) sin(2 pi f t + phase) / 2 + (p1 + p2) / 2``: the target
oscillates along the segment from ``p2`` to ``p1`` and starts (``t = 0``,
``phase = 0``) at its midpoint. A tilt rotates both points about the
midpoint, counterclockwise.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from tacitarm import _validation as v

__all__ = ["LineTask", "multidirectional"]


@dataclass(frozen=True)
class LineTask:
    """A target moving sinusoidally along a line (eq. 3).

    Parameters
    ----------
    p1, p2 : sequence of 2 float
        End points of the line before tilting [m].
    frequency : float
        Oscillation frequency f [Hz], > 0; one reaching cycle lasts ``1/f`` [s].
    tilt : float
        Rotation of the line about its midpoint [rad], counterclockwise.
    phase : float
        Phase of the sine at ``t = 0`` [rad].
    name : str
        Label for tables and plots.
    """

    p1: tuple[float, float] = (0.25, -0.5)
    p2: tuple[float, float] = (0.35, -0.1)
    frequency: float = 0.5
    tilt: float = 0.0
    phase: float = 0.0
    name: str = "line"

    def __post_init__(self) -> None:
        object.__setattr__(self, "p1", v.vector("p1 [m]", self.p1, length=2))
        object.__setattr__(self, "p2", v.vector("p2 [m]", self.p2, length=2))
        if self.p1 == self.p2:
            raise v.ParameterError(f"p1 and p2 [m] must differ, both are {self.p1}")
        object.__setattr__(
            self, "frequency", v.real("frequency [Hz]", self.frequency, positive=True)
        )
        object.__setattr__(self, "tilt", v.real("tilt [rad]", self.tilt))
        object.__setattr__(self, "phase", v.real("phase [rad]", self.phase))
        if not isinstance(self.name, str):
            raise v.ParameterError(f"name must be a string, got {self.name!r}")

    @property
    def period(self) -> float:
        """Duration of one reaching cycle [s]."""
        return 1.0 / self.frequency

    @property
    def midpoint(self) -> np.ndarray:
        """Centre of the line [m]."""
        return 0.5 * (np.array(self.p1) + np.array(self.p2))

    @property
    def amplitude(self) -> np.ndarray:
        """Half of ``p1 - p2`` after the tilt [m]."""
        half = 0.5 * (np.array(self.p1) - np.array(self.p2))
        c, s = math.cos(self.tilt), math.sin(self.tilt)
        return np.array([c * half[0] - s * half[1], s * half[0] + c * half[1]])

    @property
    def endpoints(self) -> np.ndarray:
        """The two ends of the (tilted) line [m], shape ``(2, 2)``: ``p1`` then ``p2``."""
        mid, amp = self.midpoint, self.amplitude
        return np.stack([mid + amp, mid - amp])

    def target(self, t) -> np.ndarray:
        """Target position(s) [m], shape ``(..., 2)``, at time(s) ``t`` [s]."""
        t = np.asarray(t, dtype=float)
        s = np.sin(2.0 * math.pi * self.frequency * t + self.phase)
        return self.midpoint + s[..., None] * self.amplitude

    def max_distance(self) -> float:
        """Largest distance of the target from the origin (the shoulder) [m]."""
        return float(np.max(np.linalg.norm(self.endpoints, axis=1)))

    def kernel_args(self) -> tuple:
        """``(amplitude, midpoint, omega, phase)`` for the compiled loop."""
        return (self.amplitude, self.midpoint, 2.0 * math.pi * self.frequency, self.phase)

    def tilted(self, angle: float, name: str | None = None) -> LineTask:
        """A copy with ``angle`` [rad] added to the tilt."""
        return dataclasses.replace(
            self, tilt=self.tilt + angle, name=self.name if name is None else name
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready values."""
        return v.to_mapping(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LineTask:
        """Build from :meth:`to_dict` output; unknown keys raise."""
        return v.from_mapping(cls, data)


def multidirectional(
    base: LineTask | None = None, directions: int = 3, spacing: float = math.pi / 3
) -> tuple[LineTask, ...]:
    """The paper's multidirectional set: ``directions`` lines ``spacing`` [rad] apart.

    Direction ``i`` (1-based in its name) is ``base`` tilted by ``i * spacing``;
    each starts at the common centre.
    """
    base = LineTask() if base is None else base
    n = v.integer("directions", directions, minimum=1)
    spacing = v.real("spacing [rad]", spacing)
    return tuple(base.tilted(i * spacing, name=f"direction {i + 1}") for i in range(n))
