"""Many runs at once: :func:`simulate_batch`, and the machinery :func:`simulate` shares.

Runs are grouped by what must be equal in one compiled call (the parts'
kernel functions, the number of joints, the step, the number of steps and
the shapes of the parts' parameters); each group runs in one call of a
generated loop (:mod:`tacitarm.simulation._codegen`), in parallel over
numba threads. Runs whose controller or engine has no kernel run one after
the other on the plain-Python loop.
"""

from __future__ import annotations

import dataclasses
import logging
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from tacitarm import _validation as v
from tacitarm.arm import kinematics
from tacitarm.arm.model import ArmParams
from tacitarm.controllers.base import Controller, Observation, runs_own_kernel
from tacitarm.engines import engine_class, engine_names
from tacitarm.engines.fields import ForceField
from tacitarm.kernel import Kernel
from tacitarm.metrics.cycles import (
    ENERGY_READINGS,
    accumulators,
    cycle_metrics,
    metrics_from_accumulators,
    reading_energies,
    segment_rows,
)
from tacitarm.metrics.health import assess
from tacitarm.result import N_HEAD, SimulationResult, n_slots
from tacitarm.simulation import _codegen, _loopparts
from tacitarm.simulation.stability import check_batch_stability
from tacitarm.tasks.base import Task

__all__ = ["BatchResult", "Run", "parse_record", "simulate_batch"]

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
    engine : {"native", "mujoco"}
        The physics engine.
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
    engine = engine_class(run.engine)(run.arm, dt, run.integrator)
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


def _stack(values: list[Any], what: str) -> np.ndarray:
    first = values[0]
    if isinstance(first, (bool, np.bool_)):
        return np.array(values, dtype=np.bool_)
    if isinstance(first, (int, np.integer)):
        return np.array(values, dtype=np.int64)
    if isinstance(first, (float, np.floating)):
        return np.array(values, dtype=np.float64)
    arrs = [np.asarray(x, dtype=np.float64) for x in values]
    if len(arrs) == 1:  # a run alone: a copy with a leading axis (np.stack costs 10 times more)
        return np.array(arrs[0])[None]
    if any(a.shape != arrs[0].shape for a in arrs):
        raise v.ParameterError(f"{what}: parameter shapes differ within a group")
    return np.ascontiguousarray(np.stack(arrs))


def _signature(k: Kernel | None) -> tuple:
    if k is None:
        return (None,)

    def sig(x):
        if isinstance(x, (bool, np.bool_)):
            return "b"
        if isinstance(x, (int, np.integer)):
            return "i"
        if isinstance(x, (float, np.floating)):
            return "f"
        return np.shape(x)

    return (
        k.fn,
        tuple(sig(p) for p in k.params),
        tuple(np.shape(s) for s in k.state),
        k.scratch_rows,
    )


def _group_key(p: _Prepared) -> tuple:
    r = p.run
    return (
        p.delay_steps is not None,
        r.motor_noise is not None,
        r.engine,
        r.integrator,
        p.n,
        float(r.dt),
        p.n_steps,
        float(r.max_speed),
        _signature(p.ek),
        _signature(p.ck),
        _signature(p.tk),
        _signature(p.fk),
    )


def _run_group(group: list[_Prepared], mode: str, stride: int, parallel: bool) -> None:
    """Run one group of compatible runs in one compiled call; fill each run's outputs."""
    first = group[0]
    B, n, N = len(group), first.n, first.n_steps
    run0 = first.run
    ek, ck, tk, fk = first.ek, first.ck, first.tk, first.fk

    def stacked(getter, count, what):
        return tuple(_stack([getter(p)[i] for p in group], what) for i in range(count))

    E = stacked(lambda p: p.ek.params, len(ek.params), "engine")
    C = stacked(lambda p: p.ck.params, len(ck.params), "controller")
    CS = stacked(lambda p: p.ck.state, len(ck.state), "controller state")
    T = stacked(lambda p: p.tk.params, len(tk.params), "task")
    TS = stacked(lambda p: p.tk.state, len(tk.state), "task state")
    if fk is None:
        F, FS = (), ()
    else:
        F = stacked(lambda p: p.fk.params, len(fk.params), "field")
        FS = stacked(lambda p: p.fk.state, len(fk.state), "field state")
    lengths = np.ascontiguousarray(np.stack([np.array(p.run.arm.lengths) for p in group]))
    q = np.ascontiguousarray(np.stack([p.q0 for p in group]))
    qd = np.ascontiguousarray(np.stack([p.qd0 for p in group]))
    n_seg = 0
    if mode == "cycles":
        bounds = [p.run.task.segment_bounds(N, run0.dt) for p in group]
        n_seg = max(b.shape[0] for b in bounds)
        acc = np.zeros((B, n_seg, n_slots(n)))
        rec_joint = np.empty((B, 4, 0, n))
        rec_task = np.empty((B, 2, 0, 2))
    else:
        rows = -(-N // stride)
        block = np.empty(B * rows * (4 * n + 4))
        rec_joint = block[: B * 4 * rows * n].reshape(B, 4, rows, n)
        rec_task = block[B * 4 * rows * n :].reshape(B, 2, rows, 2)
        acc = np.empty((B, 0, n_slots(n)))
    status = np.zeros((B, 3), dtype=np.int64)
    delay_steps = np.array([p.delay_steps or 0 for p in group], dtype=np.int64)
    sigma = np.array([p.run.motor_noise or 0.0 for p in group], dtype=np.float64)
    counter = np.stack([_loopparts.seed_counter(p.run.seed) for p in group])
    if first.run.engine != "native":
        for p in group:
            p.engine.reset(p.q0, p.qd0)
    counts = (
        len(ek.params),
        len(ck.params),
        len(ck.state),
        len(tk.params),
        len(tk.state),
        0 if fk is None else len(fk.params),
        0 if fk is None else len(fk.state),
    )
    entry = _codegen.loop_entry(
        ek.fn,
        ck.fn,
        tk.fn,
        None if fk is None else fk.fn,
        n,
        mode,
        bool(parallel and B > 1),
        counts,
        ek.scratch_rows,
        first.delay_steps is not None,
        first.run.motor_noise is not None,
        _codegen.LANES if B > 1 else 1,
    )
    entry(
        N,
        float(run0.dt),
        float(run0.max_speed),
        lengths,
        q,
        qd,
        E,
        C,
        CS,
        T,
        TS,
        F,
        FS,
        rec_joint,
        rec_task,
        stride,
        acc,
        n_seg,
        status,
        delay_steps,
        sigma,
        counter,
    )
    for b, p in enumerate(group):
        p.q, p.qd = q[b].copy(), qd[b].copy()
        p.status = tuple(int(x) for x in status[b])
        p.state = {name: CS[i][b].copy() for i, name in enumerate(ck.state_names)}
        if mode == "cycles":
            p.acc = acc[b]
        else:
            done = p.status[1]
            rows = -(-done // stride)
            p.series = {
                "q": rec_joint[b, 0, :rows],
                "qd": rec_joint[b, 1, :rows],
                "tau_fb": rec_joint[b, 2, :rows],
                "tau_ff": rec_joint[b, 3, :rows],
                "endpoint": rec_task[b, 0, :rows],
                "target": rec_task[b, 1, :rows],
            }
        if first.run.engine != "native":
            p.engine.sync(p.q, p.qd)


def _python_run(p: _Prepared, stride: int) -> None:
    """The plain-Python loop: one controller call and one engine step per step.

    Sensory delay and motor noise as in the compiled loop: the same buffer
    rule and the same generator (called from Python), so the same bits.
    """
    run = p.run
    eng, ctrl, task, fld = p.engine, run.controller, run.task, run.field
    dt, n, N = run.dt, p.n, p.n_steps
    lengths = run.arm.lengths
    eng.reset(p.q0, p.qd0)
    rows = -(-N // stride)
    out = {k: np.empty((rows, n)) for k in ("q", "qd", "tau_fb", "tau_ff")}
    out |= {k: np.empty((rows, 2)) for k in ("endpoint", "target")}
    p.status = (_loopparts.OK, N, -1)
    history: list[tuple] = []
    D = p.delay_steps
    counter = _loopparts.seed_counter(run.seed)
    for j in range(N):
        t = j * dt
        q, qd = eng.q, eng.qd
        pos = kinematics.endpoint(lengths, q)
        jac = kinematics.jacobian(lengths, q)
        r, rd, rdd = (np.asarray(x, dtype=float) for x in task.evaluate(t))
        sensed = (q.copy(), qd.copy(), pos, jac, r, rd, rdd)
        if D is not None:
            history.append(sensed)
            sensed = history[0] if j < D else history[-1 - D]
            if len(history) > D + 1:
                history.pop(0)
        sq, sqd, spos, sjac, sr, srd, srdd = sensed
        fb, ff = ctrl.compute(Observation(t, sq, sqd, spos, sr, sjac, dt, srd, srdd))
        fb = v.array("controller feedback torque [N m]", fb, (n,), finite=False)
        ff = v.array("controller feedforward torque [N m]", ff, (n,), finite=False)
        if j % stride == 0:
            row = j // stride
            out["q"][row], out["qd"][row], out["endpoint"][row], out["target"][row] = q, qd, pos, r
            out["tau_fb"][row], out["tau_ff"][row] = fb, ff
        tau = fb + ff
        if run.motor_noise is not None:
            tau = np.array(
                [
                    tau[i] * (1.0 + run.motor_noise * _loopparts.next_normal(counter))
                    for i in range(n)
                ]
            )
        if fld is not None:
            tau = tau + fld.joint_torque(t, q, qd, pos, jac)
        eng.step(tau)
        nq, nqd = eng.q, eng.qd
        bad = ~(np.isfinite(nq) & np.isfinite(nqd))
        fast = np.abs(nqd) > run.max_speed
        if bad.any() or fast.any():
            code = _loopparts.NONFINITE if bad.any() else _loopparts.TOO_FAST
            joint = int(np.argmax(bad) if bad.any() else np.argmax(np.abs(nqd)))
            p.status = (code, j + 1, joint)
            break
    done = p.status[1]
    rows = -(-done // stride)
    p.series = {k: a[:rows] for k, a in out.items()}
    p.q, p.qd = eng.q, eng.qd
    p.state = ctrl.get_state()


def execute(prepared: list[_Prepared], record: str, threads: int | None) -> None:
    """Run prepared runs: compiled groups in parallel, the rest on the Python loop."""
    mode, stride = parse_record(record)
    groups: dict[tuple, list[_Prepared]] = {}
    for p in prepared:
        if p.path == "compiled":
            groups.setdefault(_group_key(p), []).append(p)
        else:
            _python_run(p, 1 if mode == "cycles" else stride)
            if mode == "cycles":
                p.acc = _accumulate_series(p)
    if not groups:
        return
    old = numba.get_num_threads()
    want = old if threads is None else v.integer("threads", threads, minimum=1)
    if want > numba.config.NUMBA_NUM_THREADS:
        raise v.MachineError(
            f"threads must be at most {numba.config.NUMBA_NUM_THREADS} on this machine, got {want}"
        )
    numba.set_num_threads(want)
    try:
        for group in groups.values():
            _run_group(group, mode, stride, parallel=want > 1)
    finally:
        numba.set_num_threads(old)
    for p in prepared:
        if p.state is not None and p.path == "compiled":
            p.run.controller.set_state(p.state)


def _accumulate_series(p: _Prepared) -> np.ndarray:
    """Per-segment accumulators (layout of :mod:`._loopparts`) from a full series."""
    s, n = p.series, p.n
    bounds = p.run.task.segment_bounds(p.n_steps, p.run.dt)
    acc = np.zeros((bounds.shape[0], n_slots(n)))
    done = p.status[1]
    for k, (a, b) in enumerate(bounds):
        if b > done:
            break
        q, qd = s["q"][a:b], s["qd"][a:b]
        fb, ff = s["tau_fb"][a:b], s["tau_ff"][a:b]
        e = s["endpoint"][a:b] - s["target"][a:b]
        row = acc[k]
        row[0] = b - a
        row[1] = float(np.sum(e * e))
        row[2], row[3] = q[0, 0], q[0, 1]
        x, y = q[:, 0] - row[2], q[:, 1] - row[3]
        row[4:9] = x.sum(), y.sum(), (x * x).sum(), (y * y).sum(), (x * y).sum()
        for kind, tau in enumerate((fb + ff, fb, ff)):
            pw = tau * qd
            for i in range(n):
                base = N_HEAD + 3 * (kind * n + i)
                row[base : base + 3] = (
                    np.abs(pw[:, i]).sum(),
                    pw[:, i].sum(),
                    (tau[:, i] ** 2).sum(),
                )
    return acc


def concat_columns(parts: Sequence[Mapping[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Stack column dicts row-wise; a column missing from a part is NaN (float) there.

    The columns come in the order they are first seen.
    """
    names: dict[str, None] = {}
    for part in parts:
        names.update(dict.fromkeys(part))
    out: dict[str, np.ndarray] = {}
    for name in names:
        pieces = []
        for part in parts:
            if name in part:
                pieces.append(np.asarray(part[name]))
            else:
                rows = len(next(iter(part.values()))) if part else 0
                pieces.append(np.full(rows, np.nan))
        out[name] = np.concatenate(pieces) if pieces else np.empty(0)
    return out


def merge_cycle_columns(parts: Sequence[Mapping[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Cycle columns of several parts (each sorted), stacked and sorted by run, then cycle."""
    if not parts:
        return {}
    if len(parts) == 1:
        return dict(parts[0])
    out = concat_columns(parts)
    order = np.lexsort((out["cycle"], out["run"]))
    return {k: col[order] for k, col in out.items()}


@dataclass(frozen=True)
class BatchResult:
    """What :func:`simulate_batch` returns.

    Attributes
    ----------
    runs : tuple of Run
        The runs, in the order given.
    record : str
        The record mode.
    status : tuple of dict
        Per run: ``status`` (``"ok"`` or ``"diverged"``), ``t_stop_s`` (the time
        the run stopped [s]), ``joint`` (the offending joint or ``None``),
        ``reason``, ``path`` (``"compiled"`` or ``"python"``) and ``path_reason``.
    results : tuple of SimulationResult or None
        The time series of each run (``record="full"`` or ``"every:K"``);
        ``None`` with ``record="cycles"``.
    learned_state : tuple of dict
        The controller's learned state after each run.
    final_q, final_qd : ndarray, shape (R, n)
        Final states [rad], [rad/s] (runs with different n: a tuple of arrays).
    """

    runs: tuple[Run, ...]
    record: str
    status: tuple[dict[str, Any], ...]
    results: tuple[Any, ...] | None
    learned_state: tuple[dict[str, np.ndarray], ...]
    final_q: tuple[np.ndarray, ...]
    final_qd: tuple[np.ndarray, ...]
    _segments: tuple[Any, ...] = ()

    def __len__(self) -> int:
        return len(self.runs)

    def segment_metrics(self, i: int, energy: str = "abs_work"):
        """The :class:`~tacitarm.metrics.CycleMetrics` of run ``i`` (per cycle or trial)."""
        if self.results is not None:
            return cycle_metrics(self.results[i], energy=energy)
        acc, t_end, dt = self._segments[i]
        return metrics_from_accumulators(acc, t_end, dt, energy)

    def cycles(self):
        """Per-segment metrics as a pandas DataFrame, one row per run and cycle (or trial).

        The columns of :meth:`cycle_columns`, in its order.
        """
        import pandas as pd

        cols = self.cycle_columns()
        return pd.DataFrame(cols) if cols else pd.DataFrame()

    def cycle_columns(self) -> dict[str, np.ndarray]:
        """Per-segment metrics as columns (numpy arrays), one row per run and cycle (or trial).

        Rows sorted by run, then cycle; empty (``{}``) when no run completed a cycle.

        Columns: ``run``, ``cycle`` (1-based), ``t_end_s``, ``error_rms_m``,
        ``energy_j``, ``energy_ff_j``, ``energy_fb_j`` (the ``abs_work``
        reading), ``share_ff``, ``share_fb``, ``energy_<joint>_j`` per joint,
        ``correlation``, the cycle-to-cycle variabilities ``var_error_rms_m``,
        ``var_energy_j``, ``var_energy_ff_j``, ``var_energy_fb_j``, and for every
        named reading ``R`` of :data:`tacitarm.metrics.ENERGY_READINGS` the
        columns ``R``, ``R_ff`` and ``R_fb`` (J, or N^2 m^2 s for
        ``torque_squared``). Runs with other joints than the first group's
        have NaN in the joint columns they lack.
        """
        # one vectorised pass per group of runs with the same joints and step
        groups: dict[tuple, list[int]] = {}
        for i, run in enumerate(self.runs):
            groups.setdefault((run.arm.joint_names, float(run.dt)), []).append(i)
        frames = []
        for (names, _), members in groups.items():
            parts, t_end, run_idx, cycle_idx = [], [], [], []
            for i in members:
                if self.results is not None:
                    res = self.results[i]
                    acc = accumulators(res)
                    te = segment_rows(res)[:, 1] * res.sample_dt
                    dt = res.sample_dt
                else:
                    acc, te, dt = self._segments[i]
                parts.append(acc)
                t_end.append(te)
                run_idx.append(np.full(acc.shape[0], i, dtype=np.int64))
                cycle_idx.append(np.arange(1, acc.shape[0] + 1, dtype=np.int64))
            acc = np.concatenate(parts) if parts else np.empty((0, 0))
            if acc.shape[0] == 0:
                continue
            t_end_all = np.concatenate(t_end)
            cycle = np.concatenate(cycle_idx)
            first = cycle == 1
            base = metrics_from_accumulators(acc, t_end_all, dt)

            def var(x: np.ndarray, first: np.ndarray = first) -> np.ndarray:
                out = np.empty_like(x)
                out[0] = np.nan
                out[1:] = np.abs(np.diff(x))
                out[first] = np.nan
                return out

            cols: dict[str, Any] = {
                "run": np.concatenate(run_idx),
                "cycle": cycle,
                "t_end_s": t_end_all,
                "error_rms_m": base.error_rms,
                "energy_j": base.energy,
                "energy_ff_j": base.energy_ff,
                "energy_fb_j": base.energy_fb,
                "share_ff": base.share_ff,
                "share_fb": base.share_fb,
            }
            for j, name in enumerate(names):
                cols[f"energy_{name}_j"] = base.energy_joint[:, j]
            cols["correlation"] = base.correlation
            cols["var_error_rms_m"] = var(base.error_rms)
            cols["var_energy_j"] = var(base.energy)
            cols["var_energy_ff_j"] = var(base.energy_ff)
            cols["var_energy_fb_j"] = var(base.energy_fb)
            for reading in ENERGY_READINGS:
                if reading == "abs_work":
                    e, e_ff, e_fb = base.energy, base.energy_ff, base.energy_fb
                else:
                    e, e_ff, e_fb = reading_energies(acc, dt, reading)
                cols[reading] = e
                cols[f"{reading}_ff"] = e_ff
                cols[f"{reading}_fb"] = e_fb
            frames.append(cols)
        return merge_cycle_columns(frames)

    def runs_table(self):
        """Per-run status as a pandas DataFrame (one row per run)."""
        import pandas as pd

        return pd.DataFrame([{"run": i, **s} for i, s in enumerate(self.status)])


def _status_dict(p: _Prepared) -> dict[str, Any]:
    code, done, joint = p.status
    dt = p.run.dt
    if code == _loopparts.OK:
        return {
            "status": "ok",
            "t_stop_s": done * dt,
            "joint": None,
            "reason": "",
            "path": p.path,
            "path_reason": p.path_reason,
        }
    reason = (
        "the state became non-finite"
        if code == _loopparts.NONFINITE
        else f"its speed exceeded max_speed = {p.run.max_speed:g} rad/s"
    )
    return {
        "status": "diverged",
        "t_stop_s": done * dt,
        "joint": p.run.arm.joint_names[joint],
        "reason": reason,
        "path": p.path,
        "path_reason": p.path_reason,
    }


def _times(rows: int, step: float) -> np.ndarray:
    """``j * step`` [s] for ``j < rows``, in one array."""
    t = np.arange(rows, dtype=float)
    t *= step
    return t


def make_result(p, stride: int = 1) -> SimulationResult:
    """The :class:`SimulationResult` of one prepared and executed run."""
    run = p.run
    s = p.series
    rows = s["q"].shape[0]
    settings = {
        "duration": float(run.duration),
        "dt": float(run.dt),
        "integrator": run.integrator,
        "engine": run.engine,
        "max_speed": float(run.max_speed),
        "compiled": None,
        "path": p.path,
        "path_reason": p.path_reason,
        "record_stride": int(stride),
        "delay": run.delay,
        "motor_noise": run.motor_noise,
        "seed": int(run.seed),
    }
    return SimulationResult(
        t=_times(rows, run.dt * stride),
        **s,
        final_q=np.asarray(p.q, dtype=float),
        final_qd=np.asarray(p.qd, dtype=float),
        arm=run.arm,
        task=run.task,
        controller=run.controller.describe(),
        settings=settings,
        meta=dict(run.meta or {}),
        learned_state=dict(p.state or {}),
        field=None if run.field is None else run.field.to_dict(),
        q0=p.q0,
    )


def simulate_batch(
    runs: Sequence[Run],
    record: str = "cycles",
    threads: int | None = None,
    *,
    reset: bool = True,
    compiled: bool | None = None,
) -> BatchResult:
    """Run many simulations at once, in parallel over numba threads.

    Parameters
    ----------
    runs : sequence of Run or RunSpec
        The runs (a :class:`tacitarm.RunSpec` is built into its :class:`Run`).
        Every run is validated before any work; a bad one raises a
        :class:`~tacitarm.ParameterError` naming its index and field.
    record : str
        ``"full"`` (every step's time series), ``"every:K"`` (every K-th step),
        or ``"cycles"`` (default: the per-cycle or per-trial metrics, accumulated
        inside the loop, and no time series).
    threads : int, optional
        numba threads to use (default: numba's setting, all cores).
    reset : bool
        Reset each controller before its run (default). With ``False`` a run
        continues from the controller's learned state.
    compiled : bool, optional
        As for :func:`tacitarm.simulate`.

    Returns
    -------
    BatchResult
        A run that diverges stops and reports its own status; the others go on.
    """
    if isinstance(runs, Run) or hasattr(runs, "to_run") or not isinstance(runs, Sequence):
        raise v.ParameterError(f"runs must be a sequence of Run, got {type(runs).__name__}")
    runs = [r.to_run() if hasattr(r, "to_run") and not isinstance(r, Run) else r for r in runs]
    mode, stride = parse_record(record)
    seen: dict[int, int] = {}
    for i, r in enumerate(runs):
        if isinstance(r, Run):
            prev = seen.setdefault(id(r.controller), i)
            if prev != i:
                raise v.ParameterError(
                    f"runs[{i}].controller is the same object as runs[{prev}].controller; "
                    "give each run its own controller (their learned states would mix)"
                )
    prepared = [prepare(i, r, compiled=compiled, reset=reset) for i, r in enumerate(runs)]
    check_memory(prepared, mode, stride)
    check_batch_stability(prepared)
    execute(prepared, record, threads)
    results = None
    segments: list[Any] = []
    if mode != "cycles":
        results = tuple(assess(make_result(p, stride)) for p in prepared)
    else:
        for p in prepared:
            bounds = p.run.task.segment_bounds(p.n_steps, p.run.dt)
            done = p.status[1]
            keep = int(np.sum(bounds[:, 1] <= done))
            segments.append((p.acc[:keep], bounds[:keep, 1] * p.run.dt, p.run.dt))
    return BatchResult(
        runs=tuple(runs),
        record=record,
        status=tuple(_status_dict(p) for p in prepared),
        results=results,
        learned_state=tuple(p.state or {} for p in prepared),
        final_q=tuple(p.q for p in prepared),
        final_qd=tuple(p.qd for p in prepared),
        _segments=tuple(segments),
    )
