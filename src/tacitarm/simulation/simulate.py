"""The simulation loop: engine, controller and task put together.

:func:`simulate` runs one simulation (the batch of one of
:func:`tacitarm.simulate_batch`) and returns its :class:`SimulationResult`.
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from tacitarm import _validation as v
from tacitarm.arm.model import ArmParams
from tacitarm.controllers.base import Controller
from tacitarm.engines import engine_names, engine_options
from tacitarm.engines.fields import ForceField
from tacitarm.metrics.health import assess
from tacitarm.result import SimulationDiverged, SimulationResult
from tacitarm.simulation import _loopparts, batch
from tacitarm.simulation.batch import make_result
from tacitarm.simulation.stability import _STABILITY, check_step_stability
from tacitarm.tasks.base import Task

__all__ = ["SimulationSettings", "check_step_stability", "simulate"]

log = logging.getLogger(__name__)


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
        Physics engine by its registered name: ``"native"`` (ours), ``"mujoco"``,
        ``"ode"`` or a plugin's.
    max_speed : float
        A joint faster than this [rad/s] stops the run as diverged.
    compiled : bool or None
        ``None`` picks the compiled loop for controllers with their own kernel
        (on either engine) and the plain-Python loop for the others; ``False``
        forces the plain-Python loop; ``True`` requires the compiled loop.
    engine_options : mapping, optional
        Options of the engine (see :class:`tacitarm.Run`): checked by its
        registered schema and kept with every default filled in; ``None``
        (default) for its defaults (and then left out of :meth:`to_dict`).
    """

    duration: float
    dt: float = 1e-3
    integrator: str = "semi_implicit_euler"
    engine: str = "native"
    max_speed: float = 1000.0
    compiled: bool | None = None
    engine_options: Mapping[str, Any] | None = None

    def __post_init__(self) -> None:
        dt = v.real("dt [s]", self.dt, positive=True)
        duration = v.real("duration [s]", self.duration, positive=True)
        if dt > duration:
            raise v.ParameterError(f"dt [s] = {dt!r} must not exceed duration [s] = {duration!r}")
        if v.whole_steps(duration, dt) is None:
            raise v.ParameterError(
                f"duration [s] = {duration!r} is not a whole number of steps of dt [s] = {dt!r}: "
                "choose a dt that divides it"
            )
        object.__setattr__(self, "dt", dt)
        object.__setattr__(self, "duration", duration)
        object.__setattr__(
            self, "integrator", v.choice("integrator", self.integrator, tuple(_STABILITY))
        )
        object.__setattr__(self, "engine", v.choice("engine", self.engine, engine_names()))
        object.__setattr__(
            self, "max_speed", v.real("max_speed [rad/s]", self.max_speed, positive=True)
        )
        if self.compiled not in (None, True, False):
            raise v.ParameterError(f"compiled must be None, True or False, got {self.compiled!r}")
        if self.engine_options is not None:
            object.__setattr__(
                self,
                "engine_options",
                engine_options(self.engine, self.engine_options, "engine_options"),
            )

    @property
    def n_steps(self) -> int:
        """Number of steps."""
        return round(self.duration / self.dt)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready values (``engine_options`` only when given)."""
        out = v.to_mapping(self)
        if out["engine_options"] is None:
            del out["engine_options"]
        else:
            out["engine_options"] = dict(out["engine_options"])
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SimulationSettings:
        """Build from :meth:`to_dict` output; unknown keys raise."""
        return v.from_mapping(cls, data)


def simulate(
    arm: ArmParams | Any,
    controller: Controller | None = None,
    task: Task | None = None,
    q0=None,
    qd0=None,
    *,
    duration: float | None = None,
    dt: float = 1e-3,
    integrator: str = "semi_implicit_euler",
    engine: str = "native",
    max_speed: float = 1000.0,
    compiled: bool | None = None,
    field: ForceField | None = None,
    reset: bool = True,
    record: str = "full",
    delay: float | None = None,
    motor_noise: float | None = None,
    seed: int = 0,
    meta: Mapping[str, Any] | None = None,
    engine_options: Mapping[str, Any] | None = None,
) -> SimulationResult:
    """Run ``controller`` on ``arm`` following ``task`` and return the recorded result.

    ``simulate(spec)`` runs a :class:`tacitarm.RunSpec` (the one description of
    a run) with every setting it holds; its ``record`` of ``"cycles"`` (an
    experiment file's default) records every step here, as ``"full"``.

    Parameters
    ----------
    arm : ArmParams or RunSpec
        The plant, simulated by the engine and hidden from the controller; or
        a run spec, and then no other argument but ``compiled``, ``reset``
        and ``record``.
    controller : Controller
        A controller with its own kernel (runs compiled) or any :class:`Controller`
        subclass (runs in a plain-Python loop). Its learned state after the run
        is left on it and stored in the result.
    task : Task
        The target (:class:`~tacitarm.LineTask`, :class:`~tacitarm.CentreOutTask`, ...).
    q0 : sequence of float
        Initial joint angles [rad].
    qd0 : sequence of float, optional
        Initial joint velocities [rad/s]; zero by default.
    duration, dt, integrator, engine, max_speed, compiled
        See :class:`SimulationSettings`.
    field : ForceField, optional
        A force field at the hand, applied by the plant, unseen by the controller.
    reset : bool
        Reset the controller's learned state before the run (default); with
        ``False`` the run continues from it (learn on one task, test on another).
    record : str
        ``"full"`` (default) or ``"every:K"`` (every K-th step).
    delay : float, optional
        Sensory delay [s] on everything the controller observes (see :class:`Run`).
    motor_noise : float, optional
        Signal-dependent motor noise, the relative standard deviation [-] (see :class:`Run`).
    seed : int
        Seed of the motor noise.
    meta : mapping, optional
        Labels stored with the result (for example the preset's name).
    engine_options : mapping, optional
        Options of the engine (``{"stepper": "quick", "erp": 0.5}`` for ODE),
        checked by its registered schema; the result's ``settings`` record them
        (every default filled in) when given. See :class:`tacitarm.Run`.

    Returns
    -------
    SimulationResult
        Its :attr:`~SimulationResult.health` names what looks wrong (the
        endpoint far from the target, joints turning through full turns,
        cycles that do not settle), each also issued as a
        :class:`~tacitarm.TacitarmWarning`.

    Raises
    ------
    ParameterError
        For invalid input, naming the field.
    SimulationDiverged
        When the state becomes non-finite or a joint exceeds ``max_speed``;
        the exception holds the partial result.
    """
    if hasattr(arm, "to_run") and not isinstance(arm, ArmParams):
        given = {
            "controller": controller is not None,
            "task": task is not None,
            "q0": q0 is not None,
            "qd0": qd0 is not None,
            "duration": duration is not None,
            "dt": dt != 1e-3,
            "integrator": integrator != "semi_implicit_euler",
            "engine": engine != "native",
            "max_speed": max_speed != 1000.0,
            "field": field is not None,
            "delay": delay is not None,
            "motor_noise": motor_noise is not None,
            "seed": seed != 0,
            "meta": meta is not None,
            "engine_options": engine_options is not None,
        }
        extra = [name for name, yes in given.items() if yes]
        if extra:
            raise v.ParameterError(
                f"simulate(spec) takes its settings from the spec; got {', '.join(extra)} too "
                "(use spec.replace(...) for a changed copy; only compiled, reset and record "
                "go with a spec)"
            )
        return _simulate_spec(arm, compiled, reset, record)
    if controller is None or task is None or q0 is None or duration is None:
        given = (("controller", controller), ("task", task), ("q0", q0), ("duration", duration))
        missing = [n for n, x in given if x is None]
        raise v.ParameterError(
            f"simulate needs {', '.join(missing)} with an ArmParams (or one RunSpec alone)"
        )
    settings = SimulationSettings(
        duration, dt, integrator, engine, max_speed, compiled, engine_options
    )
    mode, stride = batch.parse_record(record)
    if mode == "cycles":
        raise v.ParameterError(
            "record must be 'full' or 'every:K' for simulate (use simulate_batch for 'cycles')"
        )
    run = batch.Run(
        arm,
        controller,
        task,
        q0,
        settings.duration,
        qd0,
        settings.dt,
        settings.integrator,
        settings.engine,
        field,
        settings.max_speed,
        dict(meta or {}),
        delay,
        motor_noise,
        seed,
        settings.engine_options,
    )
    p = batch.prepare(None, run, compiled=compiled, reset=reset)
    batch.check_memory([p], mode, stride)
    if task.max_distance() > arm.reach:
        warnings.warn(
            f"the target reaches {task.max_distance():.4g} m from the shoulder, beyond the "
            f"arm's reach of {arm.reach:.4g} m; the endpoint cannot follow it",
            v.TacitarmWarning,
            stacklevel=2,
        )
    check_step_stability(arm, controller, p.q0, settings.dt, settings.integrator)
    batch.execute([p], record, threads=None)
    result = make_result(p, stride)
    code, done, joint = p.status
    if code != _loopparts.OK:
        reason = (
            "the state became non-finite"
            if code == _loopparts.NONFINITE
            else f"its speed exceeded max_speed = {settings.max_speed:g} rad/s"
        )
        raise SimulationDiverged(
            done * settings.dt,
            joint,
            arm.joint_names[joint],
            reason,
            result,
            integrator=settings.integrator,
            dt=settings.dt,
        )
    result = assess(result)
    for message in result.health.values():
        warnings.warn(message, v.TacitarmWarning, stacklevel=2)
    log.debug("simulated %d steps on %s (%s path)", settings.n_steps, engine, p.path)
    return result


def _simulate_spec(spec, compiled, reset, record):
    """:func:`simulate` of a run spec (anything with ``to_run()`` and ``record``)."""
    run = spec.to_run()
    if record == "full" and spec.record.startswith("every:"):
        record = spec.record
    return simulate(
        run.arm,
        run.controller,
        run.task,
        run.q0,
        run.qd0,
        duration=run.duration,
        dt=run.dt,
        integrator=run.integrator,
        engine=run.engine,
        max_speed=run.max_speed,
        compiled=compiled,
        field=run.field,
        reset=reset,
        record=record,
        delay=run.delay,
        motor_noise=run.motor_noise,
        seed=run.seed,
        meta=run.meta,
        engine_options=run.engine_options,
    )
