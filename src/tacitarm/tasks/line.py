"""The cyclic line target of eq. 3 and its tilted variants.

``r(t) = (p1 - p2) sin(2 pi f t + phase) / 2 + (p1 + p2) / 2``: the target
oscillates along the segment from ``p2`` to ``p1`` and starts (``t = 0``,
``phase = 0``) at its midpoint. A tilt rotates both points about the
midpoint, counterclockwise.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numba import njit

from tacitarm import _validation as v
from tacitarm._registry import Param
from tacitarm.kernel import Kernel, fma
from tacitarm.tasks.base import TASKS, Task

__all__ = ["LineTask", "multidirectional"]


#: Steps between exact evaluations of the target's sine in the compiled kernel.
RESYNC = 1024


@njit(nogil=True, error_model="numpy", inline="always")
def line_target(j, t, params, state, r, rd, rdd):
    """Task kernel of :class:`LineTask` (signature of :mod:`tacitarm.kernel`).

    ``params = (amplitude, midpoint, omega, phase, steps_per_cycle)``,
    ``state = (osc,)`` with ``osc = (sin, cos, sin(omega dt), cos(omega dt),
    cycle, next cycle's first step)``. The sine advances by an exact rotation of
    (sin, cos) each step and is recomputed every :data:`RESYNC` steps: it agrees
    with ``sin(omega t + phase)`` to about 1e-15 and saves a sine per step.
    Returns the cycle index ``j // steps_per_cycle``, counted up at each
    boundary rather than divided (an integer division costs more than the rest
    of the kernel).
    """  # pragma: no cover - compiled
    amp, mid, omega, phase, per = params
    osc = state[0]
    if j % RESYNC == 0:
        arg = omega * t + phase
        osc[0] = math.sin(arg)
        osc[1] = math.cos(arg)
    else:
        s0 = osc[0]
        c0 = osc[1]
        osc[0] = fma(s0, osc[3], c0 * osc[2])
        osc[1] = fma(c0, osc[3], -(s0 * osc[2]))
    sn = osc[0]
    cs = osc[1]
    w2 = omega * omega
    for a in range(2):
        r[a] = fma(sn, amp[a], mid[a])
        rd[a] = omega * cs * amp[a]
        rdd[a] = -w2 * sn * amp[a]
    if j == 0:
        osc[4] = 0.0
        osc[5] = per
    elif j >= osc[5]:
        osc[4] += 1.0
        osc[5] += per
    return int(osc[4])


@dataclass(frozen=True)
class LineTask(Task):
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

    kind: ClassVar[str] = "line"
    segment_kind: ClassVar[str] = "cycle"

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

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Target position [m], velocity [m/s] and acceleration [m/s^2] at ``t`` [s]."""
        t = np.asarray(t, dtype=float)
        w = 2.0 * math.pi * self.frequency
        arg = w * t + self.phase
        s, c = np.sin(arg)[..., None], np.cos(arg)[..., None]
        amp = self.amplitude
        return self.midpoint + s * amp, w * c * amp, -w * w * s * amp

    def target(self, t) -> np.ndarray:
        """Target position(s) [m], shape ``(..., 2)``, at time(s) ``t`` [s]."""
        t = np.asarray(t, dtype=float)
        s = np.sin(2.0 * math.pi * self.frequency * t + self.phase)
        return self.midpoint + s[..., None] * self.amplitude

    def max_distance(self) -> float:
        """Largest distance of the target from the origin (the shoulder) [m]."""
        return float(np.max(np.linalg.norm(self.endpoints, axis=1)))

    def extent(self) -> float:
        """Length of the line [m]."""
        return float(2.0 * np.linalg.norm(self.amplitude))

    def steps_per_cycle(self, dt: float) -> int:
        """Steps of ``dt`` [s] in one cycle; raises unless the period is a whole number (>= 2)."""
        per = v.whole_steps(self.period, dt, minimum=2)
        if per is None:
            raise v.ParameterError(
                f"dt [s] = {dt!r} must divide the task's period of {self.period!r} s "
                "into a whole number (>= 2) of steps"
            )
        return per

    def kernel(self, dt: float) -> Kernel:
        """``params = (amplitude, midpoint, omega, phase, per)``, ``state = (osc,)``."""
        w = 2.0 * math.pi * self.frequency
        osc = np.array([0.0, 1.0, math.sin(w * dt), math.cos(w * dt), 0.0, 0.0])
        params = (
            np.array(self.amplitude, dtype=float),
            np.array(self.midpoint, dtype=float),
            float(w),
            float(self.phase),
            int(self.steps_per_cycle(dt)),
        )
        return Kernel(line_target, params, (osc,), ("osc",))

    def segment_bounds(self, n_steps: int, dt: float) -> np.ndarray:
        """Whole cycles ``[k per, (k + 1) per)``; a trailing partial cycle is left out."""
        per = self.steps_per_cycle(dt)
        starts = np.arange(n_steps // per, dtype=np.int64) * per
        return np.stack([starts, starts + per], axis=1)

    def tilted_deg(self, angle_deg: float, name: str | None = None) -> LineTask:
        """A copy with ``angle_deg`` [degrees] added to the tilt."""
        return self.tilted(math.radians(v.real("angle [deg]", angle_deg)), name)

    def tilted(self, angle: float, name: str | None = None) -> LineTask:
        """A copy with ``angle`` [rad] added to the tilt."""
        return dataclasses.replace(
            self, tilt=self.tilt + angle, name=self.name if name is None else name
        )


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


def _line_from_table(
    p1: list[float], p2: list[float], frequency_hz: float, tilt_deg: float, phase_deg: float
) -> LineTask:
    """A :class:`LineTask` from an experiment file's ``[run.task]`` (angles in degrees)."""
    return LineTask(
        p1=tuple(p1),
        p2=tuple(p2),
        frequency=frequency_hz,
        tilt=math.radians(tilt_deg),
        phase=math.radians(phase_deg),
        name=f"line tilted {tilt_deg:g} deg",
    )


def _check_line(where: str, params: dict) -> None:
    if params["p1"] == params["p2"]:
        raise v.ParameterError(f"{where}.p2: must differ from p1, both are {params['p1']}")


_D = {f.name: f.default for f in dataclasses.fields(LineTask)}
TASKS.register(
    "line",
    _line_from_table,
    params=(
        Param("p1", "point", "m", list(_D["p1"]), doc="one end of the line before the tilt"),
        Param("p2", "point", "m", list(_D["p2"]), doc="the other end"),
        Param("frequency_hz", "real", "Hz", _D["frequency"], positive=True, doc="f of eq. 3"),
        Param("tilt_deg", "real", "deg", 0.0, doc="rotation about the midpoint, counterclockwise"),
        Param("phase_deg", "real", "deg", 0.0, doc="phase of the sine at t = 0"),
    ),
    description="a target moving sinusoidally along a line (eq. 3; the paper's by default)",
    cls=LineTask,
    validate=_check_line,
    summary=lambda t: f"line tilted {t['tilt_deg']:g} deg at {t['frequency_hz']:g} Hz",
)
