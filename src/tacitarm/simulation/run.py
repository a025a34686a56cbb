"""One run as the loop takes it: :class:`Run`, its checks, and what its record will cost."""

from __future__ import annotations

import dataclasses
import logging
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tacitarm import _validation as v
from tacitarm.arm.model import ArmParams
from tacitarm.controllers.base import Controller, runs_own_kernel
from tacitarm.engines import engine_class, engine_names, engine_options
from tacitarm.engines.fields import ForceField
from tacitarm.kernel import Kernel
from tacitarm.result import n_slots
from tacitarm.simulation import _loopparts
from tacitarm.tasks.base import Task

log = logging.getLogger(__name__)

INTEGRATORS = ("semi_implicit_euler", "rk4")

#: The most steps one run may take (a documented limit: 1e10 steps of 1 ms is 116 days).
MAX_STEPS = 10**10
#: The share of this machine's memory [-] that the records of one call may take.
MEMORY_SHARE = 0.5


def physical_memory() -> int | None:
    """This machine's memory [bytes], or ``None`` where the system does not say."""
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, ValueError, OSError):  # pragma: no cover - not POSIX
        return None


def record_bytes(n_joints: int, n_steps: int, segments: int, mode: str, stride: int) -> int:
    """Bytes the loop allocates for one run's record [bytes].

    ``"full"``/``"every"``: ``4 n + 4`` doubles a recorded row (angles,
    velocities, both torques, endpoint, target), twice (the loop's block and
    the result's arrays); ``"cycles"``: :func:`tacitarm.result.n_slots` doubles
    a segment.
    """
    if mode == "cycles":
        return 8 * segments * n_slots(n_joints)
    rows = -(-n_steps // stride)
    return 2 * 8 * rows * (4 * n_joints + 4)


def check_memory(prepared: Sequence[Any], mode: str, stride: int) -> None:
    """Refuse, before any work, records that would take over :data:`MEMORY_SHARE` of memory."""
    total = 0
    worst = None
    for p in prepared:
        period = p.run.task.period
        segments = int(p.n_steps * p.run.dt / period) + 1
        nbytes = record_bytes(p.n, p.n_steps, segments, mode, stride)
        total += nbytes
        if worst is None or nbytes > worst[0]:
            worst = (nbytes, p)
    memory = physical_memory()
    if memory is None or worst is None or total <= MEMORY_SHARE * memory:
        return
    nbytes, p = worst
    where = "" if p.index is None or len(prepared) == 1 else f"runs[{p.index}]: "
    advice = (
        "record='cycles' keeps only the per-cycle metrics, or record='every:K' every K-th step"
        if mode != "cycles"
        else "a shorter duration"
    )
    raise v.MachineError(
        f"{where}duration [s] = {p.run.duration!r} at dt [s] = {p.run.dt!r} ({p.n_steps} steps) "
        f"with record {mode!r} needs about {total / 2**30:.3g} GiB for "
        f"{len(prepared)} run(s), more than {MEMORY_SHARE:g} of this machine's "
        f"{memory / 2**30:.3g} GiB: {advice}"
    )


def parse_record(record: str) -> tuple[str, int]:
    """``"full"``, ``"every:K"`` or ``"cycles"`` -> (mode, stride)."""
    if record in ("full", "cycles"):
        return record, 1
    if isinstance(record, str) and record.startswith("every:"):
        try:
            k = int(record[6:])
        except ValueError:
            k = 0
        if k >= 1:
            return ("full", 1) if k == 1 else ("every", k)
    raise v.ParameterError(
        f"record must be 'full', 'every:K' with an integer K >= 1, or 'cycles', got {record!r}"
    )


@dataclass(frozen=True)
class Run:
    """One simulation, as :func:`simulate_batch` takes it.

    Parameters
    ----------
    arm : ArmParams
        The plant.
    controller : Controller
        The controller (its learned state is read before and written after the run).
    task : Task
        The target.
    q0 : sequence of float
        Initial joint angles [rad].
    duration : float
        Simulated time [s], a whole number of steps.
    qd0 : sequence of float, optional
        Initial joint velocities [rad/s]; zero by default.
    dt : float
        Step [s].
    integrator : {"semi_implicit_euler", "rk4"}
        The integration scheme.
    engine : str
        The physics engine, by its registered name (``"native"``, ``"mujoco"``,
        ``"ode"``, or a plugin's).
    field : ForceField, optional
        A force field on the hand, applied by the plant.
    max_speed : float
        A joint faster than this [rad/s] stops the run as diverged.
    meta : mapping
        Labels stored with the run.
    delay : float, optional
        Sensory delay [s], a whole number of steps in [0, 1]: the controller
        sees every signal (angles, velocities, endpoint, Jacobian, target) this
        late; before the first delayed sample arrives it sees the initial one.
        ``None`` (default) builds the loop without a delay buffer.
    motor_noise : float, optional
        Signal-dependent motor noise (Harris and Wolpert 1998): the plant gets
        ``tau_i (1 + motor_noise * eps_i)`` with ``eps_i`` standard normal, drawn
        from ``seed``; >= 0. The recorded torques are the controller's commands.
        ``None`` (default) builds the loop without noise.
    seed : int
        Seed of the motor noise, >= 0; the same seed gives the same bits.
    engine_options : mapping, optional
        Options of the engine, as its registered schema names them (the
        keyword arguments of its constructor): for ``"ode"`` the ``stepper``
        (``"world"`` or ``"quick"``), ``quick_iterations`` (>= 1), ``erp``
        [-] in [0, 1], ``cfm`` [-] >= 0, ``inertia`` (``"given"`` or
        ``"geometry"``) and ``capsule_radius_m`` [m]
        (:data:`tacitarm.engines.ode.engine.OPTIONS`). Checked by that schema
        when the run is prepared (an unknown key raises, naming the key, the
        value and the engine's keys; ``"native"`` and ``"mujoco"`` take
        none), every default filled in. ``None`` (default) builds the engine
        with its defaults; the result's ``settings`` record them only when given.
    """

    arm: ArmParams
    controller: Controller
    task: Task
    q0: Any
    duration: float
    qd0: Any = None
    dt: float = 1e-3
    integrator: str = "semi_implicit_euler"
    engine: str = "native"
    field: ForceField | None = None
    max_speed: float = 1000.0
    meta: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    delay: float | None = None
    motor_noise: float | None = None
    seed: int = 0
    engine_options: Mapping[str, Any] | None = None


def run_engine_options(run: Run) -> dict[str, Any] | None:
    """``run.engine_options`` checked by its engine's schema, every default filled in.

    ``None`` where the run gives none. The one check of a run's engine
    options (:func:`tacitarm.engines.engine_options`); :func:`prepare` calls it.

    Raises
    ------
    ParameterError
        For an unknown engine, an unknown key (naming the key, the value and
        the engine's keys) or a value out of its bounds (``engine_options.KEY``).
    """
    if run.engine_options is None:
        return None
    return engine_options(run.engine, run.engine_options, "engine_options")


@dataclass
class _Prepared:
    """A validated run with its engine and kernels (internal)."""

    index: int
    run: Run
    n: int
    n_steps: int
    q0: np.ndarray
    qd0: np.ndarray
    engine: Any
    ek: Kernel | None
    ck: Kernel | None
    tk: Kernel
    fk: Kernel | None
    path: str
    path_reason: str
    delay_steps: int | None = None
    # filled by the loop
    q: np.ndarray | None = None
    qd: np.ndarray | None = None
    status: tuple[int, int, int] = (_loopparts.OK, 0, -1)
    series: dict[str, np.ndarray] | None = None
    acc: np.ndarray | None = None
    state: dict[str, np.ndarray] | None = None


def _err(index: int | None, message: str) -> v.ParameterError:
    return v.ParameterError(message if index is None else f"runs[{index}]: {message}")


def prepare(index: int | None, run: Run, *, compiled: bool | None, reset: bool) -> _Prepared:
    """Validate ``run`` and build its engine and kernels; errors name the run and field."""
    try:
        if not isinstance(run, Run):
            raise v.ParameterError(f"each run must be a tacitarm Run, got {type(run).__name__}")
        if not isinstance(run.arm, ArmParams):
            raise v.ParameterError(f"arm must be an ArmParams, got {type(run.arm).__name__}")
        if not isinstance(run.controller, Controller):
            raise v.ParameterError(
                f"controller must be a tacitarm Controller, got {type(run.controller).__name__}"
            )
        if not isinstance(run.task, Task):
            raise v.ParameterError(f"task must be a tacitarm Task, got {type(run.task).__name__}")
        if run.field is not None and not isinstance(run.field, ForceField):
            raise v.ParameterError(
                f"field must be a tacitarm ForceField or None, got {type(run.field).__name__}"
            )
        dt = v.real("dt [s]", run.dt, positive=True)
        duration = v.real("duration [s]", run.duration, positive=True)
        if dt > duration:
            raise v.ParameterError(f"dt [s] = {dt!r} must not exceed duration [s] = {duration!r}")
        n_steps = v.whole_steps(duration, dt)
        if n_steps is None:
            raise v.ParameterError(
                f"duration [s] = {duration!r} is not a whole number of steps of dt [s] = {dt!r}: "
                f"choose a dt that divides it"
            )
        if n_steps > MAX_STEPS:
            raise v.ParameterError(
                f"duration [s] = {duration!r} at dt [s] = {dt!r} is {n_steps:.3g} steps, more "
                f"than the {MAX_STEPS:.0e} steps a run may take"
            )
        v.choice("integrator", run.integrator, INTEGRATORS)
        v.choice("engine", run.engine, engine_names())
        options = run_engine_options(run)
        max_speed = v.real("max_speed [rad/s]", run.max_speed, positive=True)
        n = run.arm.n_joints
        ctrl = run.controller
        if ctrl.n_joints is not None and ctrl.n_joints != n:
            raise v.ParameterError(
                f"controller is built for {ctrl.n_joints} joints, the arm has {n}"
            )
        q0 = v.array("q0 [rad]", run.q0, (n,)).copy()
        qd0 = np.zeros(n) if run.qd0 is None else v.array("qd0 [rad/s]", run.qd0, (n,)).copy()
        tk = run.task.kernel(dt)
        delay_steps = None
        if run.delay is not None:
            delay = v.real("delay [s]", run.delay, nonnegative=True, maximum=1.0)
            delay_steps = v.whole_steps(delay, dt, minimum=0)
            if delay_steps is None:
                raise v.ParameterError(
                    f"delay [s] = {delay!r} must be a whole number of steps of dt [s] = {dt!r}"
                )
        if run.motor_noise is not None:
            v.real("motor_noise [-]", run.motor_noise, nonnegative=True)
        v.integer("seed", run.seed, minimum=0)
        if compiled not in (None, True, False):
            raise v.ParameterError(f"compiled must be None, True or False, got {compiled!r}")
        if reset not in (True, False):
            raise v.ParameterError(f"reset must be True or False, got {reset!r}")
    except v.ParameterError as exc:
        raise _err(index, str(exc)) from None
    del max_speed
    if reset:
        ctrl.reset()
    engine = engine_class(run.engine)(run.arm, dt, run.integrator, **(options or {}))
    ek = engine.kernel()
    own = runs_own_kernel(ctrl)
    if own:
        ck = ctrl.kernel()
        path, reason = "compiled", "the controller's own kernel"
    else:
        ck = None
        if type(ctrl).kernel is not Controller.kernel:
            reason = (
                f"{type(ctrl).__name__} overrides compute() without its own kernel(); "
                "it ran on the Python path, not on the kernel of its base class"
            )
        else:
            reason = f"{type(ctrl).__name__} has no compiled kernel"
        path = "python"
    if ek is None:
        path, reason = "python", f"engine {run.engine!r} has no compiled kernel"
    if compiled is False:
        path, reason = "python", "compiled=False was asked for"
    if compiled is True and path != "compiled":
        raise _err(index, f"compiled=True, but the run cannot be compiled: {reason}")
    fk = None if run.field is None else run.field.kernel()
    return _Prepared(
        index or 0, run, n, n_steps, q0, qd0, engine, ek, ck, tk, fk, path, reason, delay_steps
    )
