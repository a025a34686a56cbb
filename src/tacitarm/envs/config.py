"""The options of the reaching environments, checked in one place, and what they build.

:class:`ReachConfig` is what ``gymnasium.make("tacitarm/LineReach-v0", **options)``
and ``gymnasium.make_vec(...)`` take; :class:`ReachCore` turns one into the
run description, the compiled :class:`tacitarm.Session`, the spaces and the
reward that the single and the vector environment share (so their lanes give
the same bits).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from tacitarm import _validation as v
from tacitarm.envs import _kernels
from tacitarm.simulation.session import Session, SessionStep
from tacitarm.spec.runspec import RunSpec

__all__ = ["ACTION_MODES", "CENTRE_OUT_TASK", "ReachConfig", "ReachCore"]

_F64 = np.dtype(np.float64)

#: The info's float entries, in order (rows of :data:`tacitarm.envs._kernels.FLOAT_ROWS`).
_INFO_FLOATS = (
    "t_s",
    "error_rms_m",
    "error_sq_integral_m2s",
    "energy_j",
    "energy_fb_j",
    "energy_ff_j",
    "energy_agent_j",
)

#: The status code of a running lane (:attr:`tacitarm.SessionStep.status`).
_RUNNING = 0

ACTION_MODES = ("torque", "residual")

#: The centre-out task of ``tacitarm/CentreOut-v0`` (8 targets 10 cm from the
#: middle of the paper's workspace, trials of 3 s).
CENTRE_OUT_TASK: Mapping[str, Any] = {
    "kind": "centre_out",
    "centre": [0.3, -0.3],
    "radius_m": 0.1,
    "n_targets": 8,
    "n_trials": 1000,
    "hold_s": 0.5,
    "reach_s": 1.0,
    "dwell_s": 0.5,
    "back_s": 1.0,
    "seed": 1,
}


@dataclass(frozen=True)
class ReachConfig:
    """Options of a reaching environment (all SI).

    Parameters
    ----------
    task : str or mapping
        ``"line"`` (the paper's cyclic line), ``"centre_out"``
        (:data:`CENTRE_OUT_TASK`), or a run description's task table.
    load_kg : float
        Mass in the hand [kg].
    arm : mapping, optional
        Arm keys of a run description (``arm``, ``mass_scale``, ``com``, ...);
        default: the paper's arm.
    control_interval_s : float
        Time one action is held [s], a whole number of physics steps (default
        10 ms: 10 steps of 1 ms).
    episode_s : float
        Episode length [s], a whole number of control intervals; an episode
        is truncated there.
    dt_s : float
        Physics step [s].
    delay_s : float, optional
        Sensory delay [s] of what the agent and the controller sense.
    motor_noise : float, optional
        Signal-dependent motor noise [-] on the applied torque; its seed comes
        from the environment's seeded generator at each reset.
    action : {"torque", "residual"}
        ``"torque"``: the action is the whole joint torque (the ``"external"``
        controller commands nothing); ``"residual"``: it is added to what
        ``base_controller`` commands.
    base_controller : str
        The registered controller of ``"residual"`` (default ``"tacit"``).
    gains : mapping, optional
        Its gains (a run description's ``gains`` table).
    max_torque : float or sequence of float
        Bound of the action per joint [N m]; an action beyond it is clipped
        and ``info["action_clipped"]`` says so.
    error_weight : float
        Weight [1/(m^2 s)] of the integral of the squared endpoint error.
    energy_weight : float
        Weight [1/J] of the energy ``sum |tau qd| dt`` of the commanded torque
        (controller and agent, before motor noise; not a field's torque).
    max_error_m : float
        An interval whose RMS endpoint error exceeds this [m] ends the
        episode (terminated), as does a diverged simulation.
    """

    task: Any = "line"
    load_kg: float = 0.0
    arm: Mapping[str, Any] | None = None
    control_interval_s: float = 0.01
    episode_s: float = 10.0
    dt_s: float = 1e-3
    delay_s: float | None = None
    motor_noise: float | None = None
    action: str = "torque"
    base_controller: str = "tacit"
    gains: Mapping[str, Any] | None = None
    max_torque: Any = 10.0
    error_weight: float = 1000.0
    energy_weight: float = 1.0
    max_error_m: float = 0.5

    @classmethod
    def from_options(cls, options: Mapping[str, Any]) -> ReachConfig:
        """A config from keyword options; an unknown key raises, naming the allowed ones."""
        known = [f.name for f in dataclasses.fields(cls)]
        for key in options:
            if key not in known:
                raise v.ParameterError(
                    f"unknown environment option {key!r}; allowed: {', '.join(known)}"
                )
        return cls(**dict(options))

    def __post_init__(self) -> None:
        v.real("load_kg [kg]", self.load_kg, nonnegative=True)
        v.real("control_interval_s [s]", self.control_interval_s, positive=True)
        v.real("episode_s [s]", self.episode_s, positive=True)
        v.real("dt_s [s]", self.dt_s, positive=True)
        if self.delay_s is not None:
            v.real("delay_s [s]", self.delay_s, nonnegative=True)
        if self.motor_noise is not None:
            v.real("motor_noise [-]", self.motor_noise, nonnegative=True)
        v.choice("action", self.action, ACTION_MODES)
        if not isinstance(self.base_controller, str):
            raise v.ParameterError(
                f"base_controller must be a controller name, got {self.base_controller!r}"
            )
        v.real("error_weight [1/(m^2 s)]", self.error_weight, nonnegative=True)
        v.real("energy_weight [1/J]", self.energy_weight, nonnegative=True)
        v.real("max_error_m [m]", self.max_error_m, positive=True)
        if not isinstance(self.task, (str, Mapping)):
            raise v.ParameterError(
                f"task must be 'line', 'centre_out' or a task table, got {self.task!r}"
            )
        if isinstance(self.task, str):
            v.choice("task", self.task, ("line", "centre_out"))
        steps = v.whole_steps(self.control_interval_s, self.dt_s)
        if steps is None:
            raise v.ParameterError(
                f"control_interval_s [s] = {self.control_interval_s!r} must be a whole number "
                f"of steps of dt_s [s] = {self.dt_s!r}"
            )
        if v.whole_steps(self.episode_s, self.control_interval_s) is None:
            raise v.ParameterError(
                f"episode_s [s] = {self.episode_s!r} must be a whole number of control "
                f"intervals of {self.control_interval_s!r} s"
            )

    def run_table(self) -> dict[str, Any]:
        """The run description of one episode (a ``[run]`` table)."""
        table: dict[str, Any] = dict(self.arm or {})
        table["load_kg"] = float(self.load_kg)
        table["controller"] = "external" if self.action == "torque" else self.base_controller
        if self.gains is not None:
            table["gains"] = dict(self.gains)
        if isinstance(self.task, Mapping):
            table["task"] = dict(self.task)
        elif self.task == "centre_out":
            table["task"] = dict(CENTRE_OUT_TASK)
        table["duration_s"] = float(self.episode_s)
        table["dt_s"] = float(self.dt_s)
        if self.delay_s is not None:
            table["delay_s"] = float(self.delay_s)
        if self.motor_noise is not None:
            table["motor_noise"] = float(self.motor_noise)
        return table


class ReachCore:
    """What a single and a vector environment share: the run, the session, the reward.

    Parameters
    ----------
    config : ReachConfig
        The options.
    lanes : int
        Lanes of the session (1 for a single environment).
    threads : int, optional
        numba threads of the session.
    """

    def __init__(self, config: ReachConfig, lanes: int, threads: int | None = None) -> None:
        self.config = config
        try:
            spec = RunSpec.from_dict(config.run_table())
        except v.ParameterError as exc:
            # the run's duration is the episode: name the option the user gave
            text = str(exc).replace("run.duration_s", "episode_s (the run's duration_s)")
            raise v.ParameterError(f"environment options: {text}") from None
        self.spec = spec
        self.session = Session([spec.to_run() for _ in range(lanes)], threads=threads)
        self.n = self.session.n_joints
        self.dt = self.session.dt
        self.steps_per_action = int(v.whole_steps(config.control_interval_s, config.dt_s))
        self.max_actions = int(v.whole_steps(config.episode_s, config.control_interval_s))
        try:
            bound = np.broadcast_to(np.asarray(config.max_torque, dtype=np.float64), (self.n,))
        except (TypeError, ValueError):
            bound = np.full(self.n, np.nan)
        if not np.all(np.isfinite(bound)) or np.any(bound <= 0):
            raise v.ParameterError(
                f"max_torque [N m] must be positive and finite (one value, or {self.n}: one "
                "a joint), "
                f"got {config.max_torque!r}"
            )
        self.max_torque = bound.copy()
        self.obs_size = 2 * self.n + 6
        self._low = -self.max_torque
        self._high = self.max_torque.tolist()
        self._bound = min(self._high)
        self._one = (self.n,)
        self._last_step = self.max_actions * self.steps_per_action
        self._no_lanes = np.zeros(self.session.n_lanes, dtype=bool)

    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of one observation: none (angles are not wrapped; speeds stop at max_speed)."""
        high = np.full(self.obs_size, np.inf)
        return -high, high

    def check_actions(
        self, action: Any, ignore: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The actions of every lane, (N, n) float64 clipped to the bounds, and where clipped.

        Rows in ``ignore`` (lanes being reset, whose action is not used) are
        taken as zero before the checks. One compiled pass
        (:func:`tacitarm.envs._kernels.clip_actions`).
        """
        shape = (self.session.n_lanes, self.n)
        arr = np.ascontiguousarray(self._as_float(action, shape))
        torque = np.empty(shape)
        clipped = np.empty(shape[0], dtype=bool)
        skip = ignore is not None and bool(ignore.any())
        where = ignore if skip else self._no_lanes
        bad = _kernels.clip_actions(arr, where, skip, self.max_torque, torque, clipped)
        if bad >= 0:
            lane, joint = divmod(int(bad), self.n)
            raise v.ParameterError(
                f"action must be finite torques [N m], got {arr[lane, joint]!r} for lane "
                f"{lane}, joint {joint}"
            )
        return torque, clipped

    def _as_float(self, action: Any, shape: tuple[int, ...]) -> np.ndarray:
        """The action as float64 of ``shape``, not yet checked or clipped (itself if it is)."""
        arr = action
        if type(arr) is not np.ndarray or arr.dtype != _F64:
            try:
                raw = np.asarray(action)
                if raw.dtype.kind not in "fiu":
                    raise TypeError(raw.dtype)
                arr = raw.astype(np.float64)
            except (TypeError, ValueError):
                raise v.ParameterError(
                    f"action must be real joint torques [N m] of shape {shape}, got {action!r:.80}"
                ) from None
        if arr.shape != shape:
            raise v.ParameterError(
                f"action must be joint torques [N m] of shape {shape}, got shape {arr.shape}"
            )
        return arr

    def one_action(self, action: Any) -> tuple[np.ndarray, bool]:
        """One lane's action: checked, clipped (a new float64 array), and whether it was clipped.

        The same checks and numbers as :meth:`check_actions`, on Python floats
        (a few joints: a call to numpy or numba would cost more than these).
        """
        if type(action) is np.ndarray and action.dtype == _F64 and action.shape == self._one:
            vals = action.tolist()
        else:
            vals = self._as_float(action, self._one).tolist()  # raises on bad input
        if not math.isfinite(sum(vals)) and not all(map(math.isfinite, vals)):
            raise v.ParameterError(f"action must be finite torques [N m], got {vals!r:.120}")
        clipped = False
        for i, (x, hi) in enumerate(zip(vals, self._high, strict=True)):
            if x > hi:
                vals[i], clipped = hi, True
            elif x < -hi:
                vals[i], clipped = -hi, True
        return np.array(vals), clipped

    def step_one(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One control interval of a single environment (lane 0): Gymnasium's step tuple.

        The numbers of :meth:`interval` for one lane, as Python floats (the
        same operations in the same order: the same bits). Termination: the
        run diverged, or its RMS error over the interval is not at most
        ``max_error_m`` (NaN included); truncation: the episode's length.
        """
        applied, clipped = self.one_action(action)
        step = self.session.advance(self.steps_per_action, applied, copy=False)
        cnt, err, work, work_fb, work_ff, work_ext = step.window[0].tolist()
        code, steps, _joint = step.status[0].tolist()
        dt, cfg = self.dt, self.config
        err_dt, work_dt = err * dt, work * dt
        rms = math.sqrt(err / max(cnt, 1.0))
        ok = code == _RUNNING
        terminated = not ok or not rms <= cfg.max_error_m
        truncated = not terminated and steps >= self._last_step
        info = {
            "t_s": steps * dt,
            "error_rms_m": rms,
            "error_sq_integral_m2s": err_dt,
            "energy_j": work_dt,
            "energy_fb_j": work_fb * dt,
            "energy_ff_j": work_ff * dt,
            "energy_agent_j": work_ext * dt,
            "ok": ok,
            "action_clipped": clipped,
            "action_applied": applied,
        }
        reward = -(cfg.error_weight * err_dt + cfg.energy_weight * work_dt)
        return step.observation[0].copy(), reward, terminated, truncated, info

    def interval(
        self, step: SessionStep, was_reset: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool, dict[str, np.ndarray]]:
        """Every lane's numbers after an interval, in one compiled pass.

        Returns the rewards, terminated, truncated, ended (either), whether any
        lane ended, and the info's arrays: the numbers of :meth:`step_one` for
        each lane (:func:`tacitarm.envs._kernels.interval`). A lane in
        ``was_reset`` was reset at this step: reward 0, not ended.
        """
        lanes = self.session.n_lanes
        floats = np.empty((len(_kernels.FLOAT_ROWS), lanes))
        flags = np.empty((4, lanes), dtype=bool)
        cfg = self.config
        any_end = _kernels.interval(
            step.window,
            step.status,
            self.dt,
            float(cfg.error_weight),
            float(cfg.energy_weight),
            float(cfg.max_error_m),
            self._last_step,
            was_reset,
            floats,
            flags,
        )
        rows = dict(zip(_kernels.FLOAT_ROWS, floats, strict=True))
        info = {key: rows[key] for key in _INFO_FLOATS}
        info["ok"] = flags[0]
        return rows["reward"], flags[1], flags[2], flags[3], bool(any_end), info

    @staticmethod
    def noise_seed(rng: np.random.Generator) -> int:
        """A lane's motor-noise seed, drawn from its environment's generator."""
        return int(rng.integers(0, 2**62))
