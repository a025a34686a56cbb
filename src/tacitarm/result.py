"""The result of a simulation: time series plus the parameters that produced them."""

from __future__ import annotations

import dataclasses
import json
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tacitarm import _io
from tacitarm import _validation as v
from tacitarm.arm.model import ArmParams
from tacitarm.tasks.base import Task, task_from_dict

__all__ = ["N_HEAD", "SimulationDiverged", "SimulationResult", "n_slots"]

_SERIES = ("t", "q", "qd", "endpoint", "target", "tau_fb", "tau_ff")
FORMAT_VERSION = 2
#: Versions :meth:`SimulationResult.load` reads (1: before learned state and health).
READABLE_VERSIONS = (1, 2)

#: Slots of the per-segment accumulator before the per-joint ones (the loop's
#: ``record="cycles"`` layout, read by :mod:`tacitarm.metrics.cycles`).
N_HEAD = 9


def n_slots(n: int) -> int:
    """Accumulator slots per segment for ``n`` joints."""
    return N_HEAD + 9 * n


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Time series of one run and everything needed to reproduce it.

    Row ``j`` of each series is the instant ``t[j] = j dt``; the torques are
    those held over ``[t[j], t[j] + dt)``.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time [s].
    q, qd : ndarray, shape (N, n)
        Joint angles [rad] and angular velocities [rad/s].
    endpoint, target : ndarray, shape (N, 2)
        Endpoint and target positions [m].
    tau_fb, tau_ff : ndarray, shape (N, n)
        Feedback and feedforward joint torques [N m]; :attr:`tau` is their sum.
    final_q, final_qd : ndarray, shape (n,)
        State after the last step [rad], [rad/s].
    arm : ArmParams
        The plant.
    task : Task
        The target.
    controller : dict
        Description of the controller (kind, class and gains).
    settings : dict
        Step [s], integrator, engine, duration [s], the path the run took
        (``"compiled"`` or ``"python"``, and why), the record stride and the rest
        of the run's settings.
    meta : dict
        Labels (for example the preset's name).
    learned_state : dict of str to ndarray
        The controller's learned state after the run (tacit learning's
        ``integral_`` [N m s]); pass it on with ``reset=False`` to continue.
    field : dict or None
        Description of the force field at the hand, if any.
    q0 : ndarray, shape (n,)
        Initial joint angles [rad].
    health : dict of str to str
        What looks wrong with the run, by code (``"strayed"``, ``"spinning"``,
        ``"unsettled"``), each with a sentence; empty when nothing does. See
        :func:`assess`.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    endpoint: np.ndarray
    target: np.ndarray
    tau_fb: np.ndarray
    tau_ff: np.ndarray
    final_q: np.ndarray
    final_qd: np.ndarray
    arm: ArmParams
    task: Task
    controller: dict[str, Any]
    settings: dict[str, Any]
    meta: dict[str, Any] = dataclasses.field(default_factory=dict)
    learned_state: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)
    field: dict[str, Any] | None = None
    q0: np.ndarray | None = None
    health: dict[str, str] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.q0 is None:
            object.__setattr__(self, "q0", np.array(self.q[0]) if len(self.q) else self.final_q)
        for name in (*_SERIES, "final_q", "final_qd", "q0"):
            getattr(self, name).setflags(write=False)
        for arr in self.learned_state.values():
            arr.setflags(write=False)

    @property
    def status(self) -> str:
        """``"ok"``, or the codes of :attr:`health` joined by commas."""
        return ",".join(sorted(self.health)) if self.health else "ok"

    @property
    def sample_dt(self) -> float:
        """Time between recorded rows [s] (``dt`` times the record stride)."""
        return self.dt * int(self.settings.get("record_stride", 1))

    @property
    def tau(self) -> np.ndarray:
        """Applied joint torque [N m], feedback plus feedforward."""
        return self.tau_fb + self.tau_ff

    @property
    def dt(self) -> float:
        """Step [s]."""
        return float(self.settings["dt"])

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return int(self.q.shape[1])

    def feedback_integral(self) -> np.ndarray:
        """Integral of the feedback torque up to each instant [N m s], shape ``(N, n)``.

        Row ``j`` sums the feedback torque of the steps before ``t[j]``, the
        quantity tacit learning multiplies by ``C``. It is computed for every
        controller, so that feedback runs can show the term they do not apply.
        """
        csum = np.cumsum(self.tau_fb, axis=0) * self.dt
        return np.vstack([np.zeros((1, self.n_joints)), csum[:-1]])

    # --- persistence --------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write the result to ``path`` (a ``.npz`` file) atomically and return the path.

        The file appears under its name only when complete (see :mod:`tacitarm._io`).
        """
        path = Path(path)
        if path.suffix != ".npz":
            path = (
                path.with_suffix(path.suffix + ".npz") if path.suffix else path.with_suffix(".npz")
            )
        meta = {
            "format_version": FORMAT_VERSION,
            "arm": self.arm.to_dict(),
            "task": self.task.to_dict(),
            "controller": self.controller,
            "settings": self.settings,
            "meta": self.meta,
            "field": self.field,
            "health": self.health,
            "learned_state": sorted(self.learned_state),
        }
        arrays = {name: getattr(self, name) for name in (*_SERIES, "final_q", "final_qd", "q0")}
        arrays |= {f"state__{k}": a for k, a in self.learned_state.items()}
        with _io.atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez_compressed(fh, metadata=np.array(json.dumps(meta)), **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> SimulationResult:
        """Read a result written by :meth:`save`.

        Raises
        ------
        FileNotFoundError
            When there is no file.
        ParameterError
            When the file is not a complete tacitarm result (truncated, not an
            npz, from an unknown format version, or missing a field) or holds
            arrays no run could have made (not real numbers, shapes other than
            its rows and its arm's joints, times that are not strictly
            increasing, or times, motion or target that are not finite),
            naming the file, the field and what is wrong.
        """
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"no saved result at {str(path)!r}")
        name = str(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                if "metadata" not in data:
                    raise v.ParameterError(f"{name!r} is not a tacitarm result (no metadata)")
                meta = json.loads(str(data["metadata"]))
                if not isinstance(meta, dict):
                    raise v.ParameterError(f"{name!r} has metadata that is not a mapping")
                version = meta.get("format_version")
                if version not in READABLE_VERSIONS:
                    raise v.ParameterError(
                        f"{name!r} has format_version {version!r}; this tacitarm reads "
                        f"versions {list(READABLE_VERSIONS)}"
                    )
                wanted = (*_SERIES, "final_q", "final_qd") + (("q0",) if version >= 2 else ())
                missing = [k for k in wanted if k not in data]
                if missing:
                    raise v.ParameterError(f"{name!r} is missing the field(s) {missing}")
                arrays = {k: np.array(data[k]) for k in wanted}
                state = {k: np.array(data[f"state__{k}"]) for k in meta.get("learned_state", [])}
        except v.ParameterError:
            raise
        except (zipfile.BadZipFile, EOFError, ValueError, OSError) as exc:
            raise v.ParameterError(
                f"{name!r} is not a readable tacitarm result (truncated, or not an .npz "
                f"file): {type(exc).__name__}: {exc}"
            ) from None
        except KeyError as exc:
            raise v.ParameterError(f"{name!r} is missing the field {exc}") from None
        try:
            arm = ArmParams.from_dict(meta["arm"])
            task = task_from_dict(meta["task"])
            described = {
                "controller": meta["controller"],
                "settings": meta["settings"],
                "meta": meta.get("meta", {}),
                "field": meta.get("field"),
                "health": dict(meta.get("health", {})),
            }
        except KeyError as exc:
            raise v.ParameterError(f"{name!r} is missing the metadata field {exc}") from None
        except (TypeError, ValueError, v.ParameterError) as exc:
            raise v.ParameterError(f"{name!r} holds an invalid description: {exc}") from None
        arrays = _checked_series(name, arrays, arm.n_joints)
        state = {k: _real_array(name, f"state__{k}", a) for k, a in state.items()}
        try:
            return cls(**arrays, arm=arm, task=task, learned_state=state, **described)
        except (TypeError, v.ParameterError) as exc:
            raise v.ParameterError(f"{name!r} holds an invalid description: {exc}") from None


#: Fields of a saved result that must hold finite numbers: the times, the motion and the
#: target (a diverged run's torques and final state may hold an inf or a NaN).
_FINITE = ("t", "q", "qd", "endpoint", "target", "q0")


def _real_array(name: str, key: str, arr: np.ndarray) -> np.ndarray:
    """``arr`` as float64, if it holds real numbers (integers or floats) of a field ``key``."""
    if arr.dtype.kind not in "fiu":
        kinds = {"c": "complex numbers", "U": "text", "S": "bytes", "b": "booleans"}
        what = kinds.get(arr.dtype.kind, f"dtype {arr.dtype}")
        raise v.ParameterError(
            f"{name!r}: the field {key!r} must hold real numbers, got {what} ({arr.dtype})"
        )
    return arr.astype(np.float64, copy=False)


def _checked_series(name: str, arrays: dict[str, np.ndarray], n: int) -> dict[str, np.ndarray]:
    """The arrays of a saved result, checked: real, of one run's shapes, finite where needed.

    Parameters
    ----------
    name : str
        The file, for the messages.
    arrays : dict of str to ndarray
        The series (``t`` [s], ``q`` [rad], ``qd`` [rad/s], ``endpoint`` and
        ``target`` [m], ``tau_fb`` and ``tau_ff`` [N m]), ``final_q``,
        ``final_qd`` and, from format 2, ``q0``.
    n : int
        Joints of the saved arm.

    Returns
    -------
    dict of str to ndarray
        The same arrays as float64.

    Raises
    ------
    ParameterError
        Naming the file, the field, what it holds and what it must hold.
    """
    out = {k: _real_array(name, k, a) for k, a in arrays.items()}
    t = out["t"]
    if t.ndim != 1:
        raise v.ParameterError(
            f"{name!r}: the field 't' must be one time [s] per row, shape (rows,), got shape "
            f"{t.shape}"
        )
    rows = t.shape[0]
    shapes = {"t": (rows,), "final_q": (n,), "final_qd": (n,), "q0": (n,)}
    shapes |= {k: (rows, n) for k in ("q", "qd", "tau_fb", "tau_ff")}
    shapes |= {k: (rows, 2) for k in ("endpoint", "target")}
    for key, arr in out.items():
        if arr.shape != shapes[key]:
            raise v.ParameterError(
                f"{name!r}: the field {key!r} has shape {arr.shape}; a result of {rows} rows "
                f"(the length of 't') and {n} joints (its arm) has {shapes[key]}"
            )
    for key in _FINITE:
        if key in out and not np.isfinite(out[key]).all():
            bad = np.argwhere(~np.isfinite(out[key]))[0]
            where = f"{'row' if out[key].ndim == 2 else 'index'} {bad[0]}"
            raise v.ParameterError(
                f"{name!r}: the field {key!r} must hold finite numbers, got "
                f"{float(out[key][tuple(bad)])!r} at {where}"
            )
    steps = np.diff(t)
    if (steps <= 0.0).any():
        i = int(np.argmax(steps <= 0.0))
        raise v.ParameterError(
            f"{name!r}: the field 't' must be strictly increasing (one time [s] per row, "
            f"in order), got {float(t[i])!r} at index {i} then {float(t[i + 1])!r} at "
            f"index {i + 1}"
        )
    return out


class SimulationDiverged(RuntimeError):
    """A simulation blew up. ``partial`` holds the result up to the last good step.

    Attributes
    ----------
    time : float
        Time at which the state first went bad [s].
    joint : int
        Index of the first offending joint.
    joint_name : str
        Its name.
    reason : str
        What went wrong.
    partial : SimulationResult
        Everything recorded before the divergence.
    """

    def __init__(
        self,
        time: float,
        joint: int,
        joint_name: str,
        reason: str,
        partial,
        *,
        integrator: str | None = None,
        dt: float | None = None,
    ):
        self.time = time
        self.joint = joint
        self.joint_name = joint_name
        self.reason = reason
        self.partial = partial
        tries = [f"a smaller dt (for example {dt / 2:g} s)" if dt else "a smaller dt"]
        if integrator != "rk4":
            tries.append("the rk4 integrator")
        tries.append("smaller gains")
        super().__init__(
            f"simulation diverged at t = {time:.6g} s in joint {joint} ({joint_name}): {reason}. "
            "The result up to that point is in the exception's .partial attribute; "
            f"try {', '.join(tries[:-1])} or {tries[-1]}."
        )
