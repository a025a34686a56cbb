"""Executing prepared runs: grouped into compiled calls, or one by one on the Python loop."""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from tacitarm import _validation as v
from tacitarm.arm import kinematics
from tacitarm.controllers.base import Observation
from tacitarm.kernel import Kernel
from tacitarm.result import N_HEAD, n_slots
from tacitarm.simulation import _codegen, _loopparts
from tacitarm.simulation.run import (
    _Prepared,
    parse_record,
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


def stack_parts(group: list[_Prepared]) -> tuple[tuple[np.ndarray, ...], ...]:
    """The parts' parameters and states of a group, stacked with a leading run axis.

    Returns ``(E, C, CS, T, TS, F, FS)``: engine, controller and its state,
    task and its state, field and its state (empty tuples without a field).
    """
    first = group[0]

    def stacked(getter, count, what):
        return tuple(_stack([getter(p)[i] for p in group], what) for i in range(count))

    E = stacked(lambda p: p.ek.params, len(first.ek.params), "engine")
    C = stacked(lambda p: p.ck.params, len(first.ck.params), "controller")
    CS = stacked(lambda p: p.ck.state, len(first.ck.state), "controller state")
    T = stacked(lambda p: p.tk.params, len(first.tk.params), "task")
    TS = stacked(lambda p: p.tk.state, len(first.tk.state), "task state")
    if first.fk is None:
        return E, C, CS, T, TS, (), ()
    F = stacked(lambda p: p.fk.params, len(first.fk.params), "field")
    FS = stacked(lambda p: p.fk.state, len(first.fk.state), "field state")
    return E, C, CS, T, TS, F, FS


def part_counts(first: _Prepared) -> tuple[int, ...]:
    """The lengths of the parts' tuples, as :func:`._codegen.loop_entry` takes them."""
    fk = first.fk
    return (
        len(first.ek.params),
        len(first.ck.params),
        len(first.ck.state),
        len(first.tk.params),
        len(first.tk.state),
        0 if fk is None else len(fk.params),
        0 if fk is None else len(fk.state),
    )


def _run_group(group: list[_Prepared], mode: str, stride: int, parallel: bool) -> None:
    """Run one group of compatible runs in one compiled call; fill each run's outputs."""
    first = group[0]
    B, n, N = len(group), first.n, first.n_steps
    run0 = first.run
    ek, ck, tk, fk = first.ek, first.ck, first.tk, first.fk

    E, C, CS, T, TS, F, FS = stack_parts(group)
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
    counts = part_counts(first)
    entry = _codegen.loop_entry(
        ek.fn,
        ck.fn,
        tk.fn,
        None if fk is None else fk.fn,
        n,
        bool(parallel and B > 1),
        counts,
        ek.scratch_rows,
        _codegen.lanes_for(B),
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
            parallel = want > 1 and all(p.engine.thread_safe for p in group)
            _run_group(group, mode, stride, parallel=parallel)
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
