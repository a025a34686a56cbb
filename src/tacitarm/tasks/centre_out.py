"""Centre-out reaching: trials to targets on a circle, in a seeded random order.

Each trial starts with a hold at the centre; then the target moves to one
of ``n_targets`` points on a circle of radius ``radius`` around the centre
along a minimum-jerk path (Flash and Hogan 1985), rests there, and returns
to the centre along the same kind of path, so that the target is smooth and
its velocity and acceleration are defined everywhere. The targets are
visited in blocks of ``n_targets`` trials, each block a random permutation
drawn from ``seed`` (the classic layout of Shadmehr and Mussa-Ivaldi 1994).
A trial lasts ``hold + reach + dwell + back`` seconds; the metrics are per
trial.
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
from tacitarm.kernel import Kernel
from tacitarm.tasks.base import TASKS, Task

__all__ = ["CentreOutTask"]


@njit(nogil=True, error_model="numpy", inline="always")
def _min_jerk(tau):  # pragma: no cover - compiled
    """Minimum-jerk profile: position, velocity and acceleration of s(tau) on [0, 1]."""
    t2 = tau * tau
    t3 = t2 * tau
    s = t3 * (10.0 - 15.0 * tau + 6.0 * t2)
    sd = 30.0 * t2 * (1.0 - 2.0 * tau + t2)
    sdd = 60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2)
    return s, sd, sdd


@njit(nogil=True, error_model="numpy", inline="always")
def centre_out_target(j, t, params, state, r, rd, rdd):
    """Task kernel of :class:`CentreOutTask` (signature of :mod:`tacitarm.kernel`).

    ``params = (centre, offsets, steps_per_trial, hold, reach, dwell, back, dt)``
    with ``offsets`` of shape ``(n_trials, 2)`` [m]. Returns the trial index,
    or -1 after the last trial (the target then rests at the centre).
    """  # pragma: no cover - compiled
    centre, offsets, per, hold, reach, dwell, back, dt = params
    trial = j // per
    n_trials = offsets.shape[0]
    for a in range(2):
        r[a] = centre[a]
        rd[a] = 0.0
        rdd[a] = 0.0
    if trial >= n_trials:
        return -1
    tau = (j - trial * per) * dt
    if tau < hold:
        return trial
    tau -= hold
    s = 1.0
    sd = 0.0
    sdd = 0.0
    if tau < reach:
        s, sd, sdd = _min_jerk(tau / reach)
        sd /= reach
        sdd /= reach * reach
    else:
        tau -= reach
        if tau >= dwell:
            tau -= dwell
            if tau < back:
                s, sd, sdd = _min_jerk(tau / back)
                s = 1.0 - s
                sd = -sd / back
                sdd = -sdd / (back * back)
            else:
                s = 0.0
    for a in range(2):
        r[a] = centre[a] + s * offsets[trial, a]
        rd[a] = sd * offsets[trial, a]
        rdd[a] = sdd * offsets[trial, a]
    return trial


@dataclass(frozen=True)
class CentreOutTask(Task):
    """Centre-out reaching to ``n_targets`` targets on a circle.

    Parameters
    ----------
    centre : pair of float
        Centre of the circle [m] (default: the midpoint of the paper's line,
        in the middle of its workspace).
    radius : float
        Radius of the circle [m], > 0.
    n_targets : int
        Number of targets, evenly spaced from angle 0 (to the right), >= 1.
    n_trials : int
        Number of trials, >= 1; after the last one the target rests at the centre.
    hold, reach, dwell, back : float
        Durations [s] of the hold at the centre, the reach out, the rest at the
        target and the return; ``hold`` and ``dwell`` >= 0, ``reach`` and ``back`` > 0.
    seed : int
        Seed of the random order of the targets within each block.
    name : str
        Label for tables and plots.
    """

    centre: tuple[float, float] = (0.3, -0.3)
    radius: float = 0.1
    n_targets: int = 8
    n_trials: int = 48
    hold: float = 0.5
    reach: float = 0.5
    dwell: float = 0.5
    back: float = 0.5
    seed: int = 0
    name: str = "centre-out"

    kind: ClassVar[str] = "centre_out"
    segment_kind: ClassVar[str] = "trial"

    def __post_init__(self) -> None:
        object.__setattr__(self, "centre", v.vector("centre [m]", self.centre, length=2))
        object.__setattr__(self, "radius", v.real("radius [m]", self.radius, positive=True))
        object.__setattr__(self, "n_targets", v.integer("n_targets", self.n_targets, minimum=1))
        object.__setattr__(self, "n_trials", v.integer("n_trials", self.n_trials, minimum=1))
        for name in ("hold", "dwell"):
            object.__setattr__(
                self, name, v.real(f"{name} [s]", getattr(self, name), nonnegative=True)
            )
        for name in ("reach", "back"):
            object.__setattr__(
                self, name, v.real(f"{name} [s]", getattr(self, name), positive=True)
            )
        object.__setattr__(self, "seed", v.integer("seed", self.seed, minimum=0))
        if not isinstance(self.name, str):
            raise v.ParameterError(f"name must be a string, got {self.name!r}")

    @property
    def trial_duration(self) -> float:
        """Duration of one trial [s]."""
        return self.hold + self.reach + self.dwell + self.back

    @property
    def period(self) -> float:
        """Duration of one trial [s] (the segment of the metrics)."""
        return self.trial_duration

    def natural_duration(self) -> float:
        """All the trials [s]: ``n_trials`` times the trial's duration."""
        return self.n_trials * self.trial_duration

    @property
    def directions(self) -> np.ndarray:
        """Angles of the targets [rad], shape ``(n_targets,)``."""
        return 2.0 * math.pi * np.arange(self.n_targets) / self.n_targets

    def order(self) -> np.ndarray:
        """Target index of each trial, shape ``(n_trials,)``: blocks of seeded permutations."""
        rng = np.random.default_rng(self.seed)
        blocks = -(-self.n_trials // self.n_targets)
        seq = np.concatenate([rng.permutation(self.n_targets) for _ in range(blocks)])
        return seq[: self.n_trials]

    def offsets(self) -> np.ndarray:
        """Target minus centre for each trial [m], shape ``(n_trials, 2)``."""
        ang = self.directions[self.order()]
        return self.radius * np.stack([np.cos(ang), np.sin(ang)], axis=1)

    def targets(self) -> np.ndarray:
        """The targets on the circle [m], shape ``(n_targets, 2)``."""
        ang = self.directions
        return np.array(self.centre) + self.radius * np.stack([np.cos(ang), np.sin(ang)], axis=1)

    def steps_per_trial(self, dt: float) -> int:
        """Steps of ``dt`` [s] in one trial; raises unless it is a whole number (>= 2)."""
        T = self.trial_duration
        per = v.whole_steps(T, dt, minimum=2)
        if per is None:
            raise v.ParameterError(
                f"dt [s] = {dt!r} must divide the trial duration of {T!r} s into a whole "
                "number (>= 2) of steps"
            )
        return per

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Target position [m], velocity [m/s] and acceleration [m/s^2] at ``t`` [s]."""
        t = np.asarray(t, dtype=float)
        T = self.trial_duration
        trial = np.floor(t / T).astype(np.int64)
        tau = t - trial * T
        inside = (trial >= 0) & (trial < self.n_trials)
        off = np.zeros((*t.shape, 2))
        off[inside] = self.offsets()[trial[inside]]
        s = np.zeros(t.shape)
        sd = np.zeros(t.shape)
        sdd = np.zeros(t.shape)
        u = tau - self.hold
        out = (u >= 0) & (u < self.reach)
        x = np.clip(u / self.reach, 0.0, 1.0)
        s = np.where(out, x**3 * (10 - 15 * x + 6 * x**2), s)
        sd = np.where(out, 30 * x**2 * (1 - 2 * x + x**2) / self.reach, sd)
        sdd = np.where(out, 60 * x * (1 - 3 * x + 2 * x**2) / self.reach**2, sdd)
        rest = (u >= self.reach) & (u < self.reach + self.dwell)
        s = np.where(rest, 1.0, s)
        w = u - self.reach - self.dwell
        ret = (w >= 0) & (w < self.back)
        y = np.clip(w / self.back, 0.0, 1.0)
        s = np.where(ret, 1.0 - y**3 * (10 - 15 * y + 6 * y**2), s)
        sd = np.where(ret, -30 * y**2 * (1 - 2 * y + y**2) / self.back, sd)
        sdd = np.where(ret, -60 * y * (1 - 3 * y + 2 * y**2) / self.back**2, sdd)
        s, sd, sdd = (np.where(inside, z, 0.0)[..., None] for z in (s, sd, sdd))
        return np.array(self.centre) + s * off, sd * off, sdd * off

    def kernel(self, dt: float) -> Kernel:
        """``params = (centre, offsets, steps_per_trial, hold, reach, dwell, back, dt)``."""
        params = (
            np.array(self.centre, dtype=float),
            np.ascontiguousarray(self.offsets()),
            int(self.steps_per_trial(dt)),
            float(self.hold),
            float(self.reach),
            float(self.dwell),
            float(self.back),
            float(dt),
        )
        return Kernel(centre_out_target, params, (np.zeros(1),), ("unused",))

    def segment_bounds(self, n_steps: int, dt: float) -> np.ndarray:
        """Complete trials within ``n_steps`` steps."""
        per = self.steps_per_trial(dt)
        k = min(n_steps // per, self.n_trials)
        starts = np.arange(k, dtype=np.int64) * per
        return np.stack([starts, starts + per], axis=1)

    def max_distance(self) -> float:
        """Largest distance of a target from the shoulder [m]."""
        pts = np.vstack([self.targets(), np.array(self.centre)[None]])
        return float(np.max(np.linalg.norm(pts, axis=1)))

    def extent(self) -> float:
        """Diameter of the circle [m]."""
        return 2.0 * self.radius if self.n_targets > 1 else self.radius


def _centre_out_from_table(
    centre: list[float],
    radius_m: float,
    n_targets: int,
    n_trials: int,
    hold_s: float,
    reach_s: float,
    dwell_s: float,
    back_s: float,
    seed: int,
) -> CentreOutTask:
    """A :class:`CentreOutTask` from an experiment file's ``[run.task]``."""
    return CentreOutTask(
        centre=tuple(centre),
        radius=radius_m,
        n_targets=n_targets,
        n_trials=n_trials,
        hold=hold_s,
        reach=reach_s,
        dwell=dwell_s,
        back=back_s,
        seed=seed,
    )


_D = {f.name: f.default for f in dataclasses.fields(CentreOutTask)}
TASKS.register(
    "centre_out",
    _centre_out_from_table,
    params=(
        Param("centre", "point", "m", list(_D["centre"]), doc="centre of the circle"),
        Param("radius_m", "real", "m", _D["radius"], positive=True, doc="radius of the circle"),
        Param("n_targets", "int", "", _D["n_targets"], minimum=1, maximum=10_000),
        Param("n_trials", "int", "", _D["n_trials"], minimum=1, maximum=100_000),
        Param("hold_s", "real", "s", _D["hold"], minimum=0.0, doc="hold at the centre"),
        Param("reach_s", "real", "s", _D["reach"], positive=True, doc="the reach out"),
        Param("dwell_s", "real", "s", _D["dwell"], minimum=0.0, doc="rest at the target"),
        Param("back_s", "real", "s", _D["back"], positive=True, doc="the return"),
        Param("seed", "int", "", _D["seed"], minimum=0, maximum=2**63 - 1, doc="target order"),
    ),
    description="centre-out reaching to targets on a circle, in trials",
    cls=CentreOutTask,
    summary=lambda t: (
        f"centre-out, {t['n_targets']} targets at {t['radius_m']:g} m, {t['n_trials']} trials"
    ),
)
