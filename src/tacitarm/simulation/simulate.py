"""The simulation loop: engine, controller and task put together."""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from tacitarm import _validation as v
from tacitarm.arm import kinematics
from tacitarm.arm.model import ArmParams
from tacitarm.controllers.base import Controller, Observation
from tacitarm.controllers.feedback import TaskSpaceController
from tacitarm.engines import ENGINE_NAMES, engine_class
from tacitarm.engines.native import NativeEngine
from tacitarm.simulation import _fastloop
from tacitarm.simulation.result import SimulationDiverged, SimulationResult
from tacitarm.tasks.line import LineTask

__all__ = ["SimulationSettings", "simulate"]

_SERIES = ("q", "qd", "endpoint", "target", "tau_fb", "tau_ff")

log = logging.getLogger(__name__)

#: Largest ``dt * omega`` a step may take for the stiffest closed-loop mode.
#: Semi-implicit Euler on an undamped oscillator is stable for ``dt w < 2``;
#: the classical RK4 for ``dt w < 2 sqrt(2)``.
_STABILITY = {"semi_implicit_euler": 2.0, "rk4": 2.0 * math.sqrt(2.0)}


@dataclass(frozen=True)
class SimulationSettings:
    """How to run a simulation.

    Parameters
    ----------
    duration : float
        Simulated time [s], > 0, a whole number of steps.
    dt : float
        Step [s], > 0 (the paper's setting: 0.001).
    integrator : str
        ``"semi_implicit_euler"`` (default) or ``"rk4"``.
    engine : str
        Physics engine by name: ``"native"`` (ours) or ``"mujoco"``.
    max_speed : float
        A joint faster than this [rad/s] stops the run as diverged.
    compiled : bool or None
        ``None`` picks the compiled loop for built-in controllers (on either
        engine) and the plain-Python loop for user controllers; ``False``
        forces the plain-Python loop; ``True`` requires the compiled loop.
    """

    duration: float
    dt: float = 1e-3
    integrator: str = "semi_implicit_euler"
    engine: str = "native"
    max_speed: float = 1000.0
    compiled: bool | None = None

    def __post_init__(self) -> None:
        dt = v.real("dt [s]", self.dt, positive=True)
        duration = v.real("duration [s]", self.duration, positive=True)
        if dt > duration:
            raise v.ParameterError(f"dt [s] must not exceed duration {duration!r}, got {dt!r}")
        steps = round(duration / dt)
        if abs(steps * dt - duration) > 1e-9 * duration:
            raise v.ParameterError(
                f"duration [s] must be a whole number of steps of dt = {dt!r}, got {duration!r}"
            )
        object.__setattr__(self, "dt", dt)
        object.__setattr__(self, "duration", duration)
        object.__setattr__(
            self, "integrator", v.choice("integrator", self.integrator, tuple(_STABILITY))
        )
        object.__setattr__(self, "engine", v.choice("engine", self.engine, ENGINE_NAMES))
        object.__setattr__(
            self, "max_speed", v.real("max_speed [rad/s]", self.max_speed, positive=True)
        )
        if self.compiled not in (None, True, False):
            raise v.ParameterError(f"compiled must be None, True or False, got {self.compiled!r}")

    @property
    def n_steps(self) -> int:
        """Number of steps."""
        return round(self.duration / self.dt)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready values."""
        return v.to_mapping(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SimulationSettings:
        """Build from :meth:`to_dict` output; unknown keys raise."""
        return v.from_mapping(cls, data)


def _describe(controller: Controller) -> dict[str, Any]:
    describe = getattr(controller, "describe", None)
    if callable(describe):
        return describe()
    cls = type(controller)
    return {"kind": "python", "class": f"{cls.__module__}.{cls.__qualname__}"}


def check_step_stability(arm: ArmParams, controller: TaskSpaceController, q0, settings) -> None:
    """Raise when ``dt`` is too large for the stiffest mode of the closed loop at ``q0``.

    The linearised closed loop about ``q0`` has stiffness
    ``K = k J^T J + diag(A)`` and damping ``diag(B)`` on the mass matrix
    ``M(q0)``; its fastest rates are the largest eigenvalues of ``M^-1 K``
    (as ``w^2``) and ``M^-1 D``. This is a model-based check, done by the
    simulation loop, which owns both the plant and the controller.
    """
    from tacitarm.engines.native.dynamics import mass_matrix

    g = controller.gains
    M = mass_matrix(arm, q0)
    J = kinematics.jacobian(arm.lengths, q0)
    K = g.k * J.T @ J + np.diag(g.A)
    D = np.diag(g.B)
    eig = np.linalg.eigvals(np.linalg.solve(M[None], np.stack([K, D]))).real
    w2, rate = float(eig[0].max()), float(eig[1].max())
    omega = math.sqrt(max(w2, 0.0))
    # conservative bound from the modal stability regions: an oscillator with
    # frequency w and damping rate r is stable under semi-implicit Euler for
    # (dt w)^2 + 2 dt r < 4, and roughly under RK4 for (dt w / 2.83)^2 + dt r / 2.79 < 1
    if settings.integrator == "semi_implicit_euler":
        margin = (settings.dt * omega) ** 2 / 4.0 + settings.dt * rate / 2.0
    else:
        margin = (settings.dt * omega / _STABILITY["rk4"]) ** 2 + settings.dt * rate / 2.785
    if margin >= 1.0:
        dt_max = settings.dt / math.sqrt(margin) if margin > 0 else math.inf
        raise v.ParameterError(
            f"dt [s] = {settings.dt!r} is unstable for this arm and these gains with "
            f"{settings.integrator}: the stiffest closed-loop mode has {omega:.4g} rad/s and "
            f"damping rate {rate:.4g} 1/s, so dt must be below about {dt_max:.3g} s"
        )


def simulate(
    arm: ArmParams,
    controller: Controller,
    task: LineTask,
    q0,
    qd0=None,
    *,
    duration: float,
    dt: float = 1e-3,
    integrator: str = "semi_implicit_euler",
    engine: str = "native",
    max_speed: float = 1000.0,
    compiled: bool | None = None,
    meta: Mapping[str, Any] | None = None,
) -> SimulationResult:
    """Run ``controller`` on ``arm`` following ``task`` and return the recorded result.

    Parameters
    ----------
    arm : ArmParams
        The plant, simulated by the engine and hidden from the controller.
    controller : Controller
        A built-in controller (runs compiled) or any :class:`Controller` subclass
        (runs in a plain-Python loop). It is reset before the run.
    task : LineTask
        The target.
    q0 : sequence of float
        Initial joint angles [rad].
    qd0 : sequence of float, optional
        Initial joint velocities [rad/s]; zero by default.
    duration, dt, integrator, engine, max_speed, compiled
        See :class:`SimulationSettings`.
    meta : mapping, optional
        Labels stored with the result (for example the preset's name).

    Returns
    -------
    SimulationResult

    Raises
    ------
    ParameterError
        For invalid input, naming the field.
    SimulationDiverged
        When the state becomes non-finite or a joint exceeds ``max_speed``;
        the exception holds the partial result.
    """
    settings = SimulationSettings(duration, dt, integrator, engine, max_speed, compiled)
    if not isinstance(arm, ArmParams):
        raise v.ParameterError(f"arm must be an ArmParams, got {type(arm).__name__}")
    if not isinstance(controller, Controller):
        raise v.ParameterError(
            f"controller must be a tacitarm Controller, got {type(controller).__name__}"
        )
    if not isinstance(task, LineTask):
        raise v.ParameterError(f"task must be a LineTask, got {type(task).__name__}")
    n = arm.n_joints
    if controller.n_joints is not None and controller.n_joints != n:
        raise v.ParameterError(
            f"controller is built for {controller.n_joints} joints, the arm has {n}"
        )
    q0 = v.array("q0 [rad]", q0, (n,)).copy()
    qd0 = np.zeros(n) if qd0 is None else v.array("qd0 [rad/s]", qd0, (n,)).copy()
    if task.max_distance() > arm.reach:
        warnings.warn(
            f"the target reaches {task.max_distance():.4g} m from the shoulder, beyond the "
            f"arm's reach of {arm.reach:.4g} m; the endpoint cannot follow it",
            v.TacitarmWarning,
            stacklevel=2,
        )
    builtin = isinstance(controller, TaskSpaceController)
    if builtin:
        check_step_stability(arm, controller, q0, settings)
    use_compiled = builtin
    if settings.compiled is True and not use_compiled:
        raise v.ParameterError(
            "compiled=True needs a built-in controller; got "
            f"{type(controller).__name__}, which runs on the plain-Python loop"
        )
    if settings.compiled is False:
        use_compiled = False
    controller.reset()
    eng = engine_class(settings.engine)(arm, settings.dt, settings.integrator)
    N = settings.n_steps
    out = _allocate(N, n)
    status = np.zeros(3, dtype=np.int64)
    q, qd = q0.copy(), qd0.copy()
    if use_compiled and not isinstance(eng, NativeEngine):
        _mujoco_compiled(eng, controller, task, arm, settings, q, qd, out, status)
        q, qd = eng.q, eng.qd
    elif use_compiled:
        _fastloop.closed_loop(
            n, eng.integrator_code, arm.lengths, eng.model_arrays, settings.dt, N, q, qd,
            controller.kernel_args(), task.kernel_args(), settings.max_speed,
            (out["joint"], out["task"]), status,
        )  # fmt: skip
    else:
        q, qd = _python_loop(eng, controller, task, arm, settings, q, qd, out, status)
    code, done, joint = (int(x) for x in status)
    result = SimulationResult(
        t=np.multiply(np.arange(done, dtype=float), settings.dt, out=np.empty(done)),
        **{key: out[key][:done] for key in _SERIES},
        final_q=q,
        final_qd=qd,
        arm=arm,
        task=task,
        controller=_describe(controller),
        settings={**settings.to_dict(), "path": "compiled" if use_compiled else "python"},
        meta=dict(meta or {}),
    )
    if code != _fastloop.OK:
        reason = (
            "the state became non-finite"
            if code == _fastloop.NONFINITE
            else f"its speed exceeded max_speed = {settings.max_speed:g} rad/s"
        )
        raise SimulationDiverged(done * settings.dt, joint, arm.joint_names[joint], reason, result)
    log.debug("simulated %d steps on %s (%s path)", N, settings.engine, result.settings["path"])
    return result


def _mujoco_compiled(eng, controller, task, arm, settings, q, qd, out, status) -> None:
    """The compiled loop around MuJoCo's ``mj_step``."""
    from tacitarm.simulation import _mujoco_loop

    eng.reset(q, qd)
    d = eng.data
    _mujoco_loop.mujoco_closed_loop(
        arm.n_joints, eng.model._address, d._address, d.qpos, d.qvel, d.ctrl, arm.lengths,
        settings.dt, settings.n_steps, controller.kernel_args(), task.kernel_args(),
        settings.max_speed, (out["joint"], out["task"]), status,
    )  # fmt: skip


def _allocate(N: int, n: int) -> dict[str, np.ndarray]:
    """C-contiguous record arrays carved from one block.

    ``joint`` (shape ``(4, N, n)``) holds angles, velocities, feedback and
    feedforward torques; ``task`` (shape ``(2, N, 2)``) endpoint and target.
    The compiled loops take the two blocks, which keeps their argument lists
    short.
    """
    block = np.empty(N * (4 * n + 4))
    joint = block[: 4 * N * n].reshape(4, N, n)
    task = block[4 * N * n :].reshape(2, N, 2)
    return {
        "joint": joint,
        "task": task,
        "q": joint[0],
        "qd": joint[1],
        "tau_fb": joint[2],
        "tau_ff": joint[3],
        "endpoint": task[0],
        "target": task[1],
    }


def _python_loop(eng, controller, task, arm, settings, q, qd, out, status):
    """The plain-Python loop: one controller call and one engine step per step."""
    lengths = arm.lengths
    dt = settings.dt
    eng.reset(q, qd)
    n = arm.n_joints
    status[:] = (_fastloop.OK, settings.n_steps, -1)
    for j in range(settings.n_steps):
        t = j * dt
        q, qd = eng.q, eng.qd
        p = kinematics.endpoint(lengths, q)
        jac = kinematics.jacobian(lengths, q)
        r = task.target(t)
        fb, ff = controller.compute(Observation(t, q, qd, p, r, jac, dt))
        fb = v.array("controller feedback torque [N m]", fb, (n,), finite=False)
        ff = v.array("controller feedforward torque [N m]", ff, (n,), finite=False)
        out["q"][j], out["qd"][j], out["endpoint"][j], out["target"][j] = q, qd, p, r
        out["tau_fb"][j], out["tau_ff"][j] = fb, ff
        eng.step(fb + ff)
        nq, nqd = eng.q, eng.qd
        bad = ~(np.isfinite(nq) & np.isfinite(nqd))
        fast = np.abs(nqd) > settings.max_speed
        if bad.any() or fast.any():
            code = _fastloop.NONFINITE if bad.any() else _fastloop.TOO_FAST
            status[:] = (code, j + 1, int(np.argmax(bad) if bad.any() else np.argmax(np.abs(nqd))))
            return nq, nqd
    return eng.q, eng.qd
