"""The pieces of :class:`tacitarm.Session` that are not the session: what a step returns, checks.

:class:`SessionStep` (what :meth:`tacitarm.Session.advance` returns), the
observation's layout, and the checks of the runs and lanes a session is
given.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from tacitarm import _validation as v
from tacitarm._jit import cached_njit
from tacitarm.simulation import _loopparts
from tacitarm.simulation.run import MAX_STEPS, Run

#: What :attr:`SessionStep.observation` holds per lane, in order (``n`` joints).
OBSERVATION_FIELDS = (
    ("q", "n", "rad"),
    ("qd", "n", "rad/s"),
    ("endpoint", 2, "m"),
    ("target", 2, "m"),
    ("target_velocity", 2, "m/s"),
)

_F64 = np.dtype(np.float64)

#: The status code of a lane that sits out one call of :meth:`Session.advance`.
_HELD = 99

#: Names of the parts of the key that lanes of one session must share.
_KEY_FIELDS = (
    "delay (given or not)",
    "motor_noise (given or not)",
    "engine",
    "integrator",
    "number of joints",
    "dt [s]",
    "duration [s]",
    "max_speed [rad/s]",
    "engine kernel and its parameter shapes",
    "controller kernel and its parameter shapes",
    "task kernel and its parameter shapes",
    "field kernel and its parameter shapes",
)


class SessionStep:
    """What one :meth:`Session.advance` returns (arrays with a lane axis first; copies).

    Attributes
    ----------
    t : ndarray, shape (N,)
        Each lane's time after the call [s].
    observation : ndarray, shape (N, 2 n + 6)
        What the controller senses at each lane's next step (delayed when the
        run has a delay), in the order of :data:`OBSERVATION_FIELDS`: joint
        angles [rad], joint velocities [rad/s], endpoint [m], target [m],
        target velocity [m/s].
    window : ndarray, shape (N, 6)
        Sums over the call's steps, slots :data:`WINDOW_SLOTS`: steps taken,
        squared endpoint error [m^2], ``|tau qd|`` summed over the joints for
        the command (before motor noise, without a field's torque), its
        feedback part, its feedforward part (the external torque included)
        and the external torque alone [W]. Times
        ``dt`` they are energies [J] and an integral of the squared error
        [m^2 s].
    ok : ndarray of bool, shape (N,)
        False for a lane that has diverged (now or before); it stays stopped
        until it is reset.
    status : ndarray of int64, shape (N, 3)
        Per lane: the status code (0 running), the steps taken, the joint that
        diverged (-1 for none).
    """

    __slots__ = ("_dt", "observation", "status", "window")

    def __init__(self, status: np.ndarray, observation: np.ndarray, window: np.ndarray, dt: float):
        self.status = status
        self.observation = observation
        self.window = window
        self._dt = dt

    @property
    def t(self) -> np.ndarray:
        """Each lane's time after the call [s]."""
        return self.status[:, 1] * self._dt

    @property
    def ok(self) -> np.ndarray:
        """Whether each lane is still running."""
        return self.status[:, 0] == _loopparts.OK

    def __repr__(self) -> str:
        return f"SessionStep(t={self.t!r}, ok={self.ok!r})"


def all_finite(arr: np.ndarray) -> bool:
    """Whether every element of a float64 array is finite (fast for a few elements).

    A small array is summed as Python floats: a NaN or an infinity makes the
    sum non-finite, and only a sum that overflows (finite elements near
    1e308) needs the exact check.
    """
    if arr.size <= 16 and math.isfinite(sum(arr.ravel().tolist())):
        return True
    return bool(np.isfinite(arr).all())


@cached_njit(nogil=True)
def copy_finite(src, dst):  # pragma: no cover - compiled
    """Copy ``src`` into ``dst`` (both (N, n)) until an element is not finite; whether none was.

    One compiled pass: numpy's ``isfinite(...).all()`` runs AVX-512 code, after
    which a Xeon with AVX-512 (the project's 2-core machine) ran the session's
    loop about a quarter slower for a millisecond or more (see
    :mod:`tacitarm.envs._kernels`).
    """
    lanes, n = src.shape
    for b in range(lanes):
        for i in range(n):
            x = src[b, i]
            if not math.isfinite(x):
                return False
            dst[b, i] = x
    return True


def load_torque(torque: Any, ext: np.ndarray, row: tuple[int]) -> None:
    """Check an external torque [N m] of shape (n,) or (N, n) and copy it into ``ext`` (N, n).

    ``row`` is ``(n,)``. A torque that is not finite is refused (``ext`` may
    then hold part of it).
    """
    arr = torque
    if type(arr) is np.ndarray and arr.dtype == _F64 and arr.shape == row:  # the common case
        if math.isfinite(sum(arr.tolist())) or all_finite(arr):
            ext[...] = arr
            return
        raise v.ParameterError(f"torque [N m] must be finite, got {arr.tolist()!r:.120}")
    lanes, n = ext.shape
    if type(arr) is not np.ndarray or arr.dtype != _F64:
        try:
            arr = np.asarray(torque, dtype=np.float64)
        except (TypeError, ValueError):
            raise v.ParameterError(
                f"torque [N m] must be numbers of shape ({n},) or ({lanes}, {n}), "
                f"got {torque!r:.80}"
            ) from None
    if arr.shape != ext.shape and arr.shape != row:
        raise v.ParameterError(
            f"torque [N m] must have shape ({n},) or ({lanes}, {n}), got {arr.shape}"
        )
    if arr.ndim == 1 or arr.size <= 16:  # a few numbers: Python floats are quicker
        if not all_finite(arr):
            raise v.ParameterError(f"torque [N m] must be finite, got {arr.tolist()!r:.120}")
        ext[...] = arr
    elif not copy_finite(np.ascontiguousarray(arr), ext):
        raise v.ParameterError(f"torque [N m] must be finite, got {arr.tolist()!r:.120}")


def _read_only(arr: np.ndarray) -> np.ndarray:
    """A read-only view of ``arr`` (which stays writable itself)."""
    view = arr.view()
    view.flags.writeable = False
    return view


def _as_runs(runs: Any) -> list[Run]:
    if isinstance(runs, Run) or hasattr(runs, "to_run"):
        runs = [runs]
    if not isinstance(runs, Sequence) or isinstance(runs, (str, bytes)) or not runs:
        raise v.ParameterError(
            f"runs must be a Run, a RunSpec or a non-empty sequence of them, got {runs!r:.80}"
        )
    out = []
    for i, r in enumerate(runs):
        if hasattr(r, "to_run") and not isinstance(r, Run):
            r = r.to_run()
        if not isinstance(r, Run):
            raise v.ParameterError(f"runs[{i}] must be a Run or a RunSpec, got {type(r).__name__}")
        out.append(r)
    seen: dict[int, int] = {}
    for i, r in enumerate(out):
        prev = seen.setdefault(id(r.controller), i)
        if prev != i:
            raise v.ParameterError(
                f"runs[{i}].controller is the same object as runs[{prev}].controller; "
                "give each lane its own controller (their learned states would mix)"
            )
    return out


def _lanes_of(lanes: Any, total: int) -> np.ndarray:
    if lanes is None:
        return np.arange(total)
    if isinstance(lanes, (int, np.integer)) and not isinstance(lanes, bool):
        lanes = [lanes]
    try:
        idx = np.asarray(lanes)
    except (TypeError, ValueError):
        idx = np.asarray([[]], dtype=float)
    if idx.ndim == 1 and idx.size == 0:
        return np.zeros(0, dtype=np.int64)  # no lane: nothing to do
    if idx.ndim != 1 or idx.dtype.kind not in "iu" or np.any(idx < 0) or np.any(idx >= total):
        raise v.ParameterError(
            f"lanes must be None, a lane index or a sequence of lane indices in "
            f"[0, {total}), got {lanes!r:.80}"
        )
    return idx.astype(np.int64)


def _names(kernel) -> tuple[str, ...]:
    """A kernel's state names, or their indices where it names none."""
    names = tuple(kernel.state_names or ())
    return names if len(names) == len(kernel.state) else tuple(map(str, range(len(kernel.state))))


_PREPARED_INPUTS = (
    "index",
    "run",
    "n",
    "n_steps",
    "q0",
    "qd0",
    "engine",
    "ek",
    "ck",
    "tk",
    "fk",
    "path",
    "path_reason",
    "delay_steps",
)


def check_restored(checked: Mapping[str, np.ndarray], horizon: int | None, n_joints: int) -> None:
    """Refuse restored values the compiled loop must never see (bad steps, codes, states)."""
    status = checked.get("status")
    if status is not None:
        codes, steps, joints = status[:, 0], status[:, 1], status[:, 2]
        allowed = (_loopparts.OK, _loopparts.NONFINITE, _loopparts.TOO_FAST)
        if not np.all(np.isin(codes, allowed)):
            raise v.ParameterError(
                f"state['status'][:, 0] must be status codes {allowed}, got {codes.tolist()}"
            )
        top = horizon if horizon is not None else MAX_STEPS
        if np.any(steps < 0) or np.any(steps > top):
            raise v.ParameterError(
                f"state['status'][:, 1] (steps taken) must lie in [0, {top}], got {steps.tolist()}"
            )
        if np.any(joints < -1) or np.any(joints >= n_joints):
            raise v.ParameterError(
                f"state['status'][:, 2] must be a joint index or -1, got {joints.tolist()}"
            )
    for key in ("q", "qd"):
        if key in checked and not np.all(np.isfinite(checked[key])):
            raise v.ParameterError(f"state[{key!r}] must be finite")
    sums = checked.get("cycle_sums")
    if sums is not None:
        seg = sums[:, -1]
        if not np.all(np.isfinite(sums)) or np.any(seg != np.floor(seg)) or np.any(seg < -1):
            raise v.ParameterError(
                "state['cycle_sums'] must be finite, its last column a segment index >= -1"
            )
