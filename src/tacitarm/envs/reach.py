"""One reaching environment: ``tacitarm/LineReach-v0`` and ``tacitarm/CentreOut-v0``.

Observation (``Box`` of ``2 n + 6`` float64, what a controller may sense and
nothing of the dynamics, delayed when ``delay_s`` is given): joint angles
[rad] (n), joint velocities [rad/s] (n), endpoint [m] (2), target [m] (2),
target velocity [m/s] (2). Action: joint torques [N m] (``Box`` of ``n``
float64 within ``max_torque``), held over one control interval; the whole
torque (``action="torque"``) or a residual over a named controller
(``action="residual"``). Reward: ``-(error_weight * int |p - r|^2 dt +
energy_weight * sum |tau qd| dt)`` over the interval. ``info`` carries the
error, the energy and its feedback, feedforward and agent parts, the time,
whether the run is healthy and whether the action was clipped.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.error import ClosedEnvironmentError, ResetNeeded

from tacitarm import _validation as v
from tacitarm.envs.config import ReachConfig, ReachCore

__all__ = ["ReachEnv"]


class ReachEnv(gym.Env):
    """The paper's arm as a Gymnasium environment, stepped by one compiled session.

    Parameters
    ----------
    **options
        The fields of :class:`tacitarm.envs.ReachConfig` (an unknown one raises
        :class:`tacitarm.ParameterError`).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(self, render_mode: str | None = None, **options: Any) -> None:
        if render_mode is not None:
            raise v.ParameterError(f"render_mode must be None (no rendering), got {render_mode!r}")
        self.config = ReachConfig.from_options(options)
        self._core = ReachCore(self.config, lanes=1, threads=1)
        n = self._core.n
        low, high = self._core.observation_bounds()
        self.observation_space = spaces.Box(low, high, dtype=np.float64)
        bound = self._core.max_torque
        self.action_space = spaces.Box(-bound, bound, dtype=np.float64)
        self._needs_reset = True
        self._closed = False
        self.n_joints = n

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode; ``options`` may hold ``q0`` [rad] and ``qd0`` [rad/s]."""
        if self._closed:
            raise ClosedEnvironmentError("reset on a closed environment")
        super().reset(seed=seed)
        opts = dict(options or {})
        unknown = set(opts) - {"q0", "qd0"}
        if unknown:
            raise v.ParameterError(
                f"unknown reset option(s) {sorted(unknown)}; allowed: 'q0', 'qd0'"
            )
        obs = self._core.session.reset(
            seed=self._core.noise_seed(self.np_random), q0=opts.get("q0"), qd0=opts.get("qd0")
        )
        self._needs_reset = False
        return obs[0].copy(), {"t_s": 0.0}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Hold ``action`` [N m] over one control interval."""
        if self._closed:
            raise ClosedEnvironmentError("step on a closed environment")
        if self._needs_reset:
            raise ResetNeeded("call reset() before step() (and after an episode ends)")
        out = self._core.step_one(action)
        if out[2] or out[3]:
            self._needs_reset = True
        return out

    def close(self) -> None:
        """Release the session; a later reset or step raises."""
        self._closed = True
