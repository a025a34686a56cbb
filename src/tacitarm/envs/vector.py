"""A native vector environment: N lanes stepped in one compiled call over numba threads.

``gymnasium.make_vec("tacitarm/LineReach-v0", num_envs=N,
vectorization_mode="vector_entry_point")`` builds :class:`ReachVectorEnv`:
one :class:`tacitarm.Session` of N lanes, not N Python environments. Lane
``i`` gives the bits of a single :class:`~tacitarm.envs.ReachEnv` seeded
with ``seed + i`` (a test). Autoreset is Gymnasium's next-step mode: the
step after a lane's episode ended resets that lane (its action is ignored,
its reward is 0, and it is neither terminated nor truncated).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.error import ClosedEnvironmentError, ResetNeeded
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from tacitarm import _validation as v
from tacitarm.envs.config import ReachConfig, ReachCore

__all__ = ["ReachVectorEnv"]


class ReachVectorEnv(VectorEnv):
    """N reaching environments in one compiled session.

    Parameters
    ----------
    num_envs : int
        Lanes (>= 1).
    threads : int, optional
        numba threads (default: all cores).
    **options
        The fields of :class:`tacitarm.envs.ReachConfig`.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": [],
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(self, num_envs: int = 1, threads: int | None = None, **options: Any) -> None:
        self.num_envs = v.integer("num_envs", num_envs, minimum=1)
        self.config = ReachConfig.from_options(options)
        self._core = ReachCore(self.config, lanes=self.num_envs, threads=threads)
        low, high = self._core.observation_bounds()
        self.single_observation_space = spaces.Box(low, high, dtype=np.float64)
        bound = self._core.max_torque
        self.single_action_space = spaces.Box(-bound, bound, dtype=np.float64)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._rngs: list[np.random.Generator] = [seeding.np_random()[0] for _ in range(num_envs)]
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._again = False  # whether any lane is reset at the next step
        self._started = False
        self._closed = False

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every lane; ``seed`` seeds lane ``i`` with ``seed + i`` (or one seed each)."""
        if self._closed:
            raise ClosedEnvironmentError("reset on a closed environment")
        if options:
            raise v.ParameterError(f"the vector environment takes no reset options, got {options}")
        if seed is not None:
            seeds = [seed + i for i in range(self.num_envs)] if np.ndim(seed) == 0 else list(seed)
            if len(seeds) != self.num_envs:
                raise v.ParameterError(
                    f"seed must be an int or {self.num_envs} ints, got {len(seeds)}"
                )
            self._rngs = [seeding.np_random(int(s))[0] for s in seeds]
        obs = self._core.session.reset(seed=self._noise_seeds(range(self.num_envs)))
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._again = False
        self._started = True
        return obs, {"t_s": np.zeros(self.num_envs)}

    def step(self, actions: Any):
        """One control interval of every lane (next-step autoreset)."""
        if self._closed:
            raise ClosedEnvironmentError("step on a closed environment")
        if not self._started:
            raise ResetNeeded("call reset() before step()")
        core, again, was_reset = self._core, self._again, self._autoreset
        # a lane being reset ignores its action (it may be built from a diverged observation)
        torque, clipped = core.check_actions(actions, ignore=was_reset if again else None)
        if again:
            lanes = np.flatnonzero(was_reset)
            # the advance of the others computes their observation (one compiled call, not two)
            core.session.reset(lanes, seed=self._noise_seeds(lanes.tolist()), observe=False)
            going = np.flatnonzero(~was_reset)
            step = core.session.advance(core.steps_per_action, torque, lanes=going, copy=False)
        else:
            step = core.session.advance(core.steps_per_action, torque, copy=False)
        reward, terminated, truncated, ended, self._again, info = core.interval(step, was_reset)
        self._autoreset = ended
        info["action_clipped"] = clipped
        info["autoreset"] = was_reset
        every = np.ones(self.num_envs, dtype=bool)  # Gymnasium's masks: each key for every lane
        info |= {f"_{key}": every for key in list(info)}
        return step.observation.copy(), reward, terminated, truncated, info

    def _noise_seeds(self, lanes) -> list[int] | None:
        """The motor-noise seeds of ``lanes``, drawn from their generators; None without noise.

        Without motor noise a lane's seed is never read: its generator is not
        drawn from (the bits are those of a single environment all the same).
        """
        if not self._core.config.motor_noise:
            return None
        return [self._core.noise_seed(self._rngs[i]) for i in lanes]

    def close_extras(self, **kwargs: Any) -> None:
        """Release the session; a later reset or step raises."""
        self._closed = True
