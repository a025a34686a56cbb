"""Step-wise simulation: :class:`Session`, compiled once, advanced as often as you like.

A :func:`~tacitarm.simulate_batch` call runs whole simulations from step 0.
A :class:`Session` holds N runs (lanes) in one compiled loop and advances
them by any number of steps at a time; between calls it keeps everything
a whole run keeps in its locals: the plant's state, the controller's
learned state, the task's phase, the delay buffers, the noise generators
and the unflushed per-cycle sums. Advancing a run in K calls therefore
gives the bits of one whole run (a test pins it for every built-in
controller, task, field, delay and noise).

Each call may add an external torque [N m], held over the call's steps, to
what the run's own controller commands (or to nothing, with the
``"external"`` controller, which commands zero): a learning agent acts
alone, or as a residual over tacit learning or PD. The external torque is
a feedforward command: a record stores it in ``tau_ff``, and the cycle
energies count it there.

Each lane goes on from its own step, so lanes may be reset one at a time
(a Gymnasium vector environment resets a lane whose episode ended while
the others go on).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import Any

import numba
import numpy as np

from tacitarm import _validation as v
from tacitarm.result import n_slots
from tacitarm.simulation import _codegen, _loopparts
from tacitarm.simulation._loop import _group_key, part_counts, stack_parts
from tacitarm.simulation._session_parts import (
    _HELD,
    _KEY_FIELDS,
    _PREPARED_INPUTS,
    OBSERVATION_FIELDS,
    SessionStep,
    _as_runs,
    _lanes_of,
    _names,
    _read_only,
    check_restored,
    load_torque,
)
from tacitarm.simulation._template import WINDOW_SLOTS, cycle_state_size
from tacitarm.simulation.batch import BatchResult, collect
from tacitarm.simulation.run import (
    MAX_STEPS,
    Run,
    _Prepared,
    check_memory,
    parse_record,
    prepare,
)
from tacitarm.simulation.stability import check_batch_stability

log = logging.getLogger(__name__)

#: The largest seed a lane takes (the generator's counter is 64 bits; seeds are int64).
_MAX_SEED = 2**63 - 1

__all__ = ["OBSERVATION_FIELDS", "WINDOW_SLOTS", "Session", "SessionStep"]


class Session:
    """N runs in one compiled loop, advanced step by step.

    Parameters
    ----------
    runs : Run, RunSpec, or sequence of them
        The lanes. They must share what one compiled loop shares: the parts'
        kernels and parameter shapes, the number of joints, ``dt``, the
        duration, the integrator, the engine, ``max_speed``, and whether a
        delay and motor noise are given (an error names the first lane and
        setting that differs). Every lane needs a compiled controller. Each
        run's ``duration`` [s] bounds what a record may hold; a session
        recording ``"none"`` or ``"cycles"`` may run past it.
    record : {"none", "cycles", "full", "every:K"}
        What :meth:`result` can return: nothing (default; each step's
        interval sums only), the per-cycle metrics, or the time series of
        every (K-th) step. A record holds one run's duration.
    threads : int, optional
        numba threads per call (default: numba's setting).

    Notes
    -----
    A session is built once: the runs are validated, the loop compiled and
    the arrays allocated in the constructor; :meth:`advance` checks its own
    arguments only. Not safe to advance from two threads at once.
    """

    def __init__(self, runs: Any, *, record: str = "none", threads: int | None = None) -> None:
        runs = _as_runs(runs)
        if record == "none":
            mode, stride = "none", 1
        else:
            mode, stride = parse_record(record)
        self._record, self._mode, self._stride = record, mode, stride
        prepared = [prepare(i, r, compiled=True, reset=True) for i, r in enumerate(runs)]
        key0 = _group_key(prepared[0])
        for p in prepared[1:]:
            key = _group_key(p)
            if key != key0:
                which = next(
                    _KEY_FIELDS[k]
                    for k, (a, b) in enumerate(zip(key0, key, strict=True))
                    if a != b
                )
                raise v.ParameterError(
                    f"runs[{p.index}] differs from runs[0] in its {which}; the lanes of one "
                    "session share one compiled loop (use one session per kind of run)"
                )
        if mode in ("full", "every", "cycles"):
            check_memory(prepared, mode, stride)
        check_batch_stability(prepared)
        self._threads = None if threads is None else v.integer("threads", threads, minimum=1)
        if self._threads is not None and self._threads > numba.config.NUMBA_NUM_THREADS:
            raise v.MachineError(
                f"threads must be at most {numba.config.NUMBA_NUM_THREADS} on this machine, "
                f"got {self._threads}"
            )
        self._prepared = prepared
        self._runs = tuple(runs)
        first = prepared[0]
        B, n, N = len(prepared), first.n, first.n_steps
        self.n_lanes, self.n_joints, self.dt = B, n, float(first.run.dt)
        ek, ck, tk, fk = first.ek, first.ck, first.tk, first.fk
        self._kernels = (ek, ck, tk, fk)

        self._E, self._C, self._CS, self._T, self._TS, self._F, self._FS = stack_parts(prepared)
        self._CS0 = tuple(a.copy() for a in self._CS)
        self._TS0 = tuple(a.copy() for a in self._TS)
        self._TSC = tuple(a.copy() for a in self._TS)  # the observation's copy (scratch)
        self._FS0 = tuple(a.copy() for a in self._FS)
        self._lengths = np.ascontiguousarray(
            np.stack([np.array(p.run.arm.lengths) for p in prepared])
        )
        self._q = np.ascontiguousarray(np.stack([p.q0 for p in prepared]))
        self._qd = np.ascontiguousarray(np.stack([p.qd0 for p in prepared]))
        self._q_start = self._q.copy()
        self._qd_start = self._qd.copy()
        self._status = np.zeros((B, 3), dtype=np.int64)
        self._status[:, 2] = -1
        self._delay = first.delay_steps is not None
        self._delay_steps = np.array([p.delay_steps or 0 for p in prepared], dtype=np.int64)
        self._sigma = np.array([p.run.motor_noise or 0.0 for p in prepared], dtype=np.float64)
        self._seeds = np.array([p.run.seed for p in prepared], dtype=np.int64)
        self._counter = np.stack([_loopparts.seed_counter(s) for s in self._seeds])
        W = int(self._delay_steps.max()) + 1 if self._delay else 1
        self._H = (
            np.zeros((B, W, n)),
            np.zeros((B, W, n)),
            np.zeros((B, W, 2)),
            np.zeros((B, W, 2, n)),
            np.zeros((B, W, 2)),
            np.zeros((B, W, 2)),
            np.zeros((B, W, 2)),
        )
        self._xs = np.zeros((B, cycle_state_size(n)))
        self._xs[:, -1] = -1.0
        self._n_seg = 0
        self._bounds = None
        if mode == "cycles":
            self._bounds = first.run.task.segment_bounds(N, first.run.dt)
            self._n_seg = int(self._bounds.shape[0])
        self._acc = np.zeros((B, self._n_seg, n_slots(n)))
        if mode in ("full", "every"):
            rows = -(-N // stride)
            self._rec_joint = np.zeros((B, 4, rows, n))
            self._rec_task = np.zeros((B, 2, rows, 2))
        else:
            self._rec_joint = np.empty((B, 4, 0, n))
            self._rec_task = np.empty((B, 2, 0, 2))
        self._horizon = N if mode in ("full", "every") else None
        self._ext = np.zeros((B, n))
        self._ext_set = False  # whether _ext may hold a torque other than zero
        self._row = (n,)
        self._win = np.zeros((B, len(WINDOW_SLOTS)))
        self._obs = np.zeros((B, 2 * n + 6))
        counts = part_counts(first)
        want = numba.get_num_threads() if self._threads is None else self._threads
        # one lane, or an engine stepping on its library's global state: the calling thread
        self._parallel = bool(B > 1 and want > 1 and all(p.engine.thread_safe for p in prepared))
        self._pin = self._parallel and self._threads is not None  # set numba's threads a call
        self._entry, make_state = _codegen.loop_entry(
            ek.fn,
            ck.fn,
            tk.fn,
            None if fk is None else fk.fn,
            n,
            self._parallel,
            counts,
            ek.scratch_rows,
            _codegen.lanes_for(B),
            True,
        )
        self._native = first.run.engine == "native"
        self._max_speed = float(first.run.max_speed)
        # one object that refers to every array above (written in place from here on,
        # never rebound: the object does not own their memory, this tuple keeps them alive)
        self._kept = self._args(0)[1:]
        self._S = make_state(*self._kept)
        self._fast = None
        # what advance(..., copy=False) returns: read-only views of the live arrays
        self._live = SessionStep(
            *(_read_only(a) for a in (self._status, self._obs, self._win)), self.dt
        )
        self.reset()

    # -- what the session is -----------------------------------------------------------

    @property
    def runs(self) -> tuple[Run, ...]:
        """The lanes' runs, in order."""
        return self._runs

    @property
    def steps(self) -> np.ndarray:
        """Each lane's steps taken since its reset (a copy), shape (N,)."""
        return self._status[:, 1].copy()

    @property
    def t(self) -> np.ndarray:
        """Each lane's time [s], shape (N,)."""
        return self._status[:, 1] * self.dt

    @property
    def ok(self) -> np.ndarray:
        """Whether each lane is running (False once it diverged), shape (N,)."""
        return self._status[:, 0] == _loopparts.OK

    def observation(self) -> np.ndarray:
        """What each lane's controller senses at its next step (a copy; :class:`SessionStep`)."""
        return self._obs.copy()

    # -- driving it ----------------------------------------------------------------------

    def reset(
        self,
        lanes: Any = None,
        *,
        seed: int | Sequence[int] | None = None,
        q0: Any = None,
        qd0: Any = None,
        observe: bool = True,
    ) -> np.ndarray | None:
        """Start lanes afresh at step 0: plant, controller, task, delay, noise, sums.

        Parameters
        ----------
        lanes : int or sequence of int, optional
            The lanes to reset (default: all).
        seed : int or sequence of int, optional
            The motor noise's seed per lane (one for all, or one each), >= 0;
            default: each run's own seed.
        q0 : array_like, shape (n,) or (k, n), optional
            Start joint angles [rad], for all reset lanes or one row each;
            default: each run's own.
        qd0 : array_like, shape (n,) or (k, n), optional
            Start joint velocities [rad/s]; default: each run's own.
        observe : bool
            If False, the observation is not computed now (a compiled call
            over every lane): the next :meth:`advance` computes it for every
            lane, advanced or not, and :meth:`observation` is stale until then.

        Returns
        -------
        ndarray, shape (N, 2 n + 6), or None
            The observation of every lane (see :class:`SessionStep`); None if
            not ``observe``.
        """
        idx = _lanes_of(lanes, self.n_lanes)
        k, n = idx.shape[0], self.n_joints
        q = self._q_start[idx] if q0 is None else self._rows("q0 [rad]", q0, k)
        qd = self._qd_start[idx] if qd0 is None else self._rows("qd0 [rad/s]", qd0, k)
        if seed is None:
            seeds = self._seeds[idx].tolist()
        else:
            raw = [seed] * k if np.ndim(seed) == 0 else list(seed)
            if len(raw) != k:
                raise v.ParameterError(
                    f"seed must be one int or {k} ints (one a lane), got {seed!r}"
                )
            seeds = raw
            if not all(type(s) is int and 0 <= s <= _MAX_SEED for s in raw):
                seeds = [v.integer("seed", s, minimum=0) for s in raw]
                if any(s > _MAX_SEED for s in seeds):
                    raise v.ParameterError(f"seed must be at most 2**63 - 1, got {seed!r:.80}")
        self._q[idx] = q
        self._qd[idx] = qd
        self._status[idx] = (_loopparts.OK, 0, -1)
        for live, start in zip(
            (*self._CS, *self._TS, *self._FS), (*self._CS0, *self._TS0, *self._FS0), strict=True
        ):
            live[idx] = start[idx]
        if k:
            self._counter[idx] = np.stack([_loopparts.seed_counter(s) for s in seeds])
        self._xs[idx] = 0.0
        self._xs[idx, -1] = -1.0
        self._acc[idx] = 0.0
        if not self._native:
            for i, lane in enumerate(idx):
                self._prepared[lane].engine.reset(q[i], qd[i])
        del n
        if not observe:
            return None
        self._call(0)
        return self._obs.copy()

    def advance(
        self, n_steps: int, torque: Any = None, *, lanes: Any = None, copy: bool = True
    ) -> SessionStep:
        """Advance the running lanes by ``n_steps`` steps.

        Parameters
        ----------
        n_steps : int
            Steps [-] (>= 0); ``n_steps * dt`` [s] of simulated time.
        torque : array_like, shape (n,) or (N, n), optional
            External joint torque [N m], held over the steps, added to each
            lane's controller command (the same for every lane, or one row
            each); finite. Default: none.
        lanes : int or sequence of int, optional
            Advance only these lanes (default: all); the others keep their
            step and state (their interval sums are zero).
        copy : bool
            If True (default) the step holds copies; if False it holds the
            session's own arrays, read-only views that the next call of
            :meth:`advance`, :meth:`reset` or :meth:`set_state` overwrites
            (a loop that reads each step at once saves the copies).

        Returns
        -------
        SessionStep
            The lanes' time, next observation, interval sums and health.

        Raises
        ------
        tacitarm.ParameterError
            If ``n_steps`` or ``torque`` is malformed, or a record would pass
            its run's duration.
        """
        if type(n_steps) is not int or not 0 <= n_steps <= MAX_STEPS:  # the common case first
            if (
                isinstance(n_steps, bool)
                or not isinstance(n_steps, (int, np.integer))
                or not 0 <= n_steps <= MAX_STEPS
            ):
                raise v.ParameterError(
                    f"n_steps must be an integer in [0, {MAX_STEPS:.0e}], got {n_steps!r}"
                )
            n_steps = int(n_steps)
        if torque is None:
            if self._ext_set:
                self._ext.fill(0.0)
                self._ext_set = False
        else:
            self._set_torque(torque)
        idx = None if lanes is None else _lanes_of(lanes, self.n_lanes)
        if self._horizon is not None:
            steps = self._status[:, 1] if idx is None else self._status[idx, 1]
            last = (int(steps.max()) if steps.size else 0) + n_steps
            if last > self._horizon:
                raise v.ParameterError(
                    f"n_steps = {n_steps} would take a lane to step {last}, past its run's "
                    f"{self._horizon} steps ({self._horizon * self.dt:g} s), which a "
                    f"record {self._record!r} holds; record 'none' or 'cycles' runs on"
                )
        if lanes is None:
            self._call(n_steps)
        else:
            held = np.ones(self.n_lanes, dtype=bool)
            held[idx] = False
            held &= self._status[:, 0] == _loopparts.OK
            self._status[held, 0] = _HELD  # the loop skips a lane whose code is not OK
            try:
                self._call(n_steps)
            finally:
                self._status[held, 0] = _loopparts.OK
        if copy:
            return SessionStep(self._status.copy(), self._obs.copy(), self._win.copy(), self.dt)
        return self._live

    def _set_torque(self, torque: Any) -> None:
        self._ext_set = True  # (a refused torque may have been copied in part)
        load_torque(torque, self._ext, self._row)

    def _rows(self, what: str, value: Any, k: int) -> np.ndarray:
        n = self.n_joints
        try:
            arr = np.asarray(value)
            if arr.dtype.kind not in "fiu":
                raise TypeError(arr.dtype)
            arr = arr.astype(np.float64)
        except (TypeError, ValueError):
            raise v.ParameterError(
                f"{what} must be real numbers of shape ({n},) or ({k}, {n}), got {value!r:.80}"
            ) from None
        if arr.shape == (n,):
            arr = np.broadcast_to(arr, (k, n))
        if arr.shape != (k, n) or not np.all(np.isfinite(arr)):
            raise v.ParameterError(
                f"{what} must be finite, of shape ({n},) or ({k}, {n}), got {value!r:.80}"
            )
        return arr

    def _args(self, n_steps: int) -> tuple:
        return (
            n_steps,
            self.dt,
            self._max_speed,
            self._lengths,
            self._q,
            self._qd,
            self._E,
            self._C,
            self._CS,
            self._T,
            self._TS,
            self._F,
            self._FS,
            self._rec_joint,
            self._rec_task,
            self._stride,
            self._acc,
            self._n_seg,
            self._status,
            self._delay_steps,
            self._sigma,
            self._counter,
            self._H,
            self._xs,
            self._ext,
            self._win,
            self._obs,
            self._TSC,
        )

    def _call(self, n_steps: int) -> None:
        if self._fast is not None and not self._pin:
            self._fast(n_steps, self._S)
            return
        old = None
        if self._pin and numba.get_num_threads() != self._threads:
            old = numba.get_num_threads()
            numba.set_num_threads(self._threads)
        try:
            if self._fast is None:
                self._entry(n_steps, self._S)
                # the compiled function for these argument types, called without numba's
                # dispatch (the types never change: the arrays are written in place)
                disp = self._entry
                sig = (disp.typeof_pyval(n_steps), disp.typeof_pyval(self._S))
                cres = getattr(disp, "overloads", {}).get(sig)
                if cres is not None:
                    self._fast = cres.entry_point
            else:
                self._fast(n_steps, self._S)
        finally:
            if old is not None:
                numba.set_num_threads(old)

    # -- its state ----------------------------------------------------------------------

    def _state_arrays(self) -> dict[str, np.ndarray]:
        first = self._prepared[0]
        out = {
            "status": self._status,
            "q": self._q,
            "qd": self._qd,
            "noise_counter": self._counter,
            "cycle_sums": self._xs,
            "cycle_acc": self._acc,
            "rec_joint": self._rec_joint,
            "rec_task": self._rec_task,
        }
        for name, arr in zip(_names(first.ck), self._CS, strict=True):
            out[f"controller.{name}"] = arr
        for name, arr in zip(_names(first.tk), self._TS, strict=True):
            out[f"task.{name}"] = arr
        if first.fk is not None:
            for name, arr in zip(_names(first.fk), self._FS, strict=True):
                out[f"field.{name}"] = arr
        names = ("q", "qd", "endpoint", "jacobian", "target", "target_velocity", "target_acc")
        for name, arr in zip(names, self._H, strict=True):
            out[f"delay.{name}"] = arr
        return out

    def state(self) -> dict[str, np.ndarray]:
        """Everything the lanes carry from one step to the next (copies, lane axis first).

        Keys: ``status`` (code, steps, joint), ``q`` [rad], ``qd`` [rad/s],
        ``controller.<name>`` (its learned state, e.g. ``controller.integral_``
        [N m s]), ``task.<name>``, ``field.<i>``, ``noise_counter``,
        ``delay.<signal>`` (the sensed signals' ring buffers), ``cycle_sums``
        and ``cycle_acc`` (the per-cycle sums), and the record's arrays.
        """
        return {k: a.copy() for k, a in self._state_arrays().items()}

    def set_state(self, state: Mapping[str, Any]) -> np.ndarray:
        """Restore what :meth:`state` returned (all keys, or some of them).

        On the native engine the session then goes on with the bits it would
        have had. MuJoCo and ODE keep their own state inside the library: it
        is set from ``q`` and ``qd`` (``engine.reset``), so a run continued
        there is the same physics but may differ in the last bits.

        Returns
        -------
        ndarray
            The observation of every lane.

        Raises
        ------
        tacitarm.ParameterError
            On an unknown key, or an array of another shape or kind.
        """
        if not isinstance(state, Mapping):
            raise v.ParameterError(f"state must be a mapping, got {type(state).__name__}")
        live = self._state_arrays()
        checked = {}
        for key, value in state.items():
            if key not in live:
                raise v.ParameterError(
                    f"state has an unknown key {key!r}; allowed: {', '.join(live)}"
                )
            arr = np.asarray(value)
            if arr.shape != live[key].shape or arr.dtype.kind != live[key].dtype.kind:
                raise v.ParameterError(
                    f"state[{key!r}] must be {live[key].dtype} of shape {live[key].shape}, "
                    f"got {arr.dtype} of shape {arr.shape}"
                )
            checked[key] = arr
        check_restored(checked, self._horizon, self.n_joints)
        for key, arr in checked.items():
            live[key][...] = arr
        if not self._native and ("q" in checked or "qd" in checked):
            for lane, p in enumerate(self._prepared):
                p.engine.reset(self._q[lane], self._qd[lane])
        self._call(0)
        return self._obs.copy()

    def __reduce__(self):
        raise TypeError(
            "a Session holds compiled state and cannot be pickled; pickle its runs "
            "(Session.runs, or the RunSpecs) and its state() and build a new one"
        )

    # -- what it recorded ------------------------------------------------------------------

    def result(self) -> BatchResult:
        """The lanes so far, as :func:`~tacitarm.simulate_batch` gives them with this record.

        A lane advanced to its run's duration gives exactly what a whole run
        gives; earlier, the result stops at the lane's step (cycles not yet
        complete are left out).

        Raises
        ------
        tacitarm.ParameterError
            If the session records ``"none"``.
        """
        if self._mode == "none":
            raise v.ParameterError(
                "this session records 'none'; build it with record='cycles', 'full' or "
                "'every:K' to get a result"
            )
        names = self._prepared[0].ck.state_names
        out: list[_Prepared] = []
        for b, p in enumerate(self._prepared):
            done = int(self._status[b, 1])
            q = _Prepared(**{f: getattr(p, f) for f in _PREPARED_INPUTS})
            q.q, q.qd = self._q[b].copy(), self._qd[b].copy()
            q.status = tuple(int(x) for x in self._status[b])
            if q.status[0] == _loopparts.OK:
                q.status = (_loopparts.OK, done, -1)
            q.state = {name: self._CS[i][b].copy() for i, name in enumerate(names)}
            if self._mode == "cycles":
                acc = self._acc[b].copy()
                cur = int(self._xs[b, -1])
                if 0 <= cur < self._n_seg:
                    acc[cur] += self._xs[b, :-1]
                q.acc = acc
            else:
                rows = -(-done // self._stride)
                q.series = {
                    "q": self._rec_joint[b, 0, :rows].copy(),
                    "qd": self._rec_joint[b, 1, :rows].copy(),
                    "tau_fb": self._rec_joint[b, 2, :rows].copy(),
                    "tau_ff": self._rec_joint[b, 3, :rows].copy(),
                    "endpoint": self._rec_task[b, 0, :rows].copy(),
                    "target": self._rec_task[b, 1, :rows].copy(),
                }
            out.append(q)
        return collect(out, self._runs, self._record)
