"""The result of a simulation: time series plus the parameters that produced them."""

from __future__ import annotations

import dataclasses
import json
import math
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numba import njit

from tacitarm import _io
from tacitarm import _validation as v
from tacitarm.arm.model import ArmParams
from tacitarm.tasks.base import Task, task_from_dict

__all__ = ["SimulationDiverged", "SimulationResult", "assess"]

_SERIES = ("t", "q", "qd", "endpoint", "target", "tau_fb", "tau_ff")
FORMAT_VERSION = 2
#: Versions :meth:`SimulationResult.load` reads (1: before learned state and health).
READABLE_VERSIONS = (1, 2)

#: Relative change of the last cycle's error or energy over the one before it
#: above which a run counts as not settled.
SETTLE_TOLERANCE = 0.02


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
            npz, from an unknown format version, or missing a field), naming the
            file and what is wrong.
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
            return cls(
                **arrays,
                arm=ArmParams.from_dict(meta["arm"]),
                task=task_from_dict(meta["task"]),
                controller=meta["controller"],
                settings=meta["settings"],
                meta=meta.get("meta", {}),
                learned_state=state,
                field=meta.get("field"),
                health=dict(meta.get("health", {})),
            )
        except KeyError as exc:
            raise v.ParameterError(f"{name!r} is missing the metadata field {exc}") from None
        except (TypeError, v.ParameterError) as exc:
            raise v.ParameterError(f"{name!r} holds an invalid description: {exc}") from None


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


@njit(cache=True, nogil=True)
def _travel(q, q0, every):  # pragma: no cover - compiled
    """Largest excursion [rad] of each joint from ``q0``: rows ``0, every, ...`` and the last."""
    rows, n = q.shape
    out = np.zeros(n)
    if rows == 0:
        return out
    for j in range(0, rows + every, every):
        r = min(j, rows - 1)
        for i in range(n):
            d = abs(q[r, i] - q0[i])
            if d > out[i]:
                out[i] = d
    return out


@njit(cache=True, nogil=True)
def _segment_sums(endpoint, target, tau_fb, tau_ff, qd, lo, hi):  # pragma: no cover - compiled
    """Rows ``[lo, hi)``: sum and largest of the squared endpoint error [m^2], and
    ``sum |(tau_fb + tau_ff) qd|`` [W] (the energy per step over ``dt``)."""
    sq = 0.0
    far = 0.0
    work = 0.0
    n = qd.shape[1]
    for r in range(lo, hi):
        ex = endpoint[r, 0] - target[r, 0]
        ey = endpoint[r, 1] - target[r, 1]
        e2 = ex * ex + ey * ey
        sq += e2
        if e2 > far:
            far = e2
        for i in range(n):
            work += abs((tau_fb[r, i] + tau_ff[r, i]) * qd[r, i])
    return sq, far, work


def assess(result: SimulationResult) -> SimulationResult:
    """Return ``result`` with :attr:`~SimulationResult.health` filled in.

    The rules, each a code with a sentence:

    ``strayed``
        In the last complete segment (cycle or trial) the endpoint was farther
        from the target than the task's own extent (the line's length, the
        circle's diameter): it is not following the task.
    ``spinning``
        A joint turned more than a full turn (2 pi rad) away from its start
        (looked at every 8th recorded row and the last).
    ``unsettled``
        For a periodic task with at least three whole cycles: the last cycle's
        RMS error grew by more than :data:`SETTLE_TOLERANCE` (relative) over the
        cycle before, or its energy changed by more than that and by no less
        than in the cycle before (the changes do not shrink). A run still
        learning or still in its start-up transient, whose changes shrink, is
        not flagged.
    """
    health: dict[str, str] = {}
    names = result.arm.joint_names
    if result.q.shape[0] > 0:
        # every 8th row and the last (a health check, not a measurement: a joint moves
        # far less than a turn in 8 steps, and this keeps the check cheap)
        travel = _travel(result.q, np.asarray(result.q0, dtype=float), 8)
        worst = int(np.argmax(travel))
        if travel[worst] > 2.0 * math.pi:
            health["spinning"] = (
                f"joint {worst} ({names[worst]}) turned {travel[worst] / (2 * math.pi):.1f} full "
                "turns away from its start: the run is not a reaching movement"
            )
    try:
        from tacitarm.metrics.cycles import segment_rows

        bounds = segment_rows(result)
    except v.ParameterError:
        bounds = np.empty((0, 2), dtype=np.int64)
    sums = {}
    for lo, hi in bounds[-3:] if bounds.shape[0] else ():
        sums[(int(lo), int(hi))] = _segment_sums(
            result.endpoint, result.target, result.tau_fb, result.tau_ff, result.qd, lo, hi
        )
    if bounds.shape[0] >= 1:
        a, b = bounds[-1]
        far = math.sqrt(sums[(int(a), int(b))][1])
        extent = result.task.extent()
        if far > extent:
            health["strayed"] = (
                f"in the last {result.task.segment_kind} the endpoint strayed {far:.3g} m "
                f"from the target, more than the task's extent of {extent:.3g} m"
            )
    if result.task.segment_kind == "cycle" and bounds.shape[0] >= 3:
        last = []
        for lo, hi in bounds[-3:]:
            sq, _, work = sums[(int(lo), int(hi))]
            last.append((math.sqrt(sq / max(int(hi - lo), 1)), work))
        (_, w0), (e1, w1), (e2, w2) = last
        problems = []
        d_err = (e2 - e1) / e1 if e1 > 0 else 0.0
        d_prev = (w1 - w0) / w0 if w0 > 0 else 0.0
        d_energy = (w2 - w1) / w1 if w1 > 0 else 0.0
        if d_err > SETTLE_TOLERANCE:
            problems.append(f"the RMS error grew by {100 * d_err:.1f} % in the last cycle")
        if abs(d_energy) > SETTLE_TOLERANCE and abs(d_energy) >= abs(d_prev):
            problems.append(
                f"the energy changed by {100 * d_energy:+.1f} % in the last cycle, no less than "
                f"the {100 * d_prev:+.1f} % of the cycle before"
            )
        if problems:
            health["unsettled"] = (
                "the cycles are not settling: "
                + "; ".join(problems)
                + f" (tolerance {100 * SETTLE_TOLERANCE:g} %)"
            )
    return dataclasses.replace(result, health=health)
