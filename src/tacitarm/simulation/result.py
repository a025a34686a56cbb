"""The result of a simulation: time series plus the parameters that produced them."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tacitarm import _validation as v
from tacitarm.arm.model import ArmParams
from tacitarm.tasks.line import LineTask

__all__ = ["SimulationDiverged", "SimulationResult"]

_SERIES = ("t", "q", "qd", "endpoint", "target", "tau_fb", "tau_ff")
FORMAT_VERSION = 1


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
    task : LineTask
        The target.
    controller : dict
        Description of the controller (kind and gains).
    settings : dict
        Step [s], integrator, engine, duration [s] and the rest of the run's settings.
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
    task: LineTask
    controller: dict[str, Any]
    settings: dict[str, Any]
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in (*_SERIES, "final_q", "final_qd"):
            getattr(self, name).setflags(write=False)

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
        """Write the result to ``path`` (a ``.npz`` file) and return the path."""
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
        }
        arrays = {name: getattr(self, name) for name in (*_SERIES, "final_q", "final_qd")}
        np.savez_compressed(path, metadata=np.array(json.dumps(meta)), **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> SimulationResult:
        """Read a result written by :meth:`save`."""
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"no saved result at {str(path)!r}")
        with np.load(path, allow_pickle=False) as data:
            if "metadata" not in data:
                raise v.ParameterError(f"{str(path)!r} is not a tacitarm result (no metadata)")
            meta = json.loads(str(data["metadata"]))
            arrays = {name: np.array(data[name]) for name in (*_SERIES, "final_q", "final_qd")}
        if meta.get("format_version") != FORMAT_VERSION:
            raise v.ParameterError(
                f"{str(path)!r} has format_version {meta.get('format_version')!r}; "
                f"this tacitarm reads version {FORMAT_VERSION}"
            )
        return cls(
            **arrays,
            arm=ArmParams.from_dict(meta["arm"]),
            task=LineTask.from_dict(meta["task"]),
            controller=meta["controller"],
            settings=meta["settings"],
            meta=meta["meta"],
        )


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

    def __init__(self, time: float, joint: int, joint_name: str, reason: str, partial):
        self.time = time
        self.joint = joint
        self.joint_name = joint_name
        self.reason = reason
        self.partial = partial
        super().__init__(
            f"simulation diverged at t = {time:.6g} s in joint {joint} ({joint_name}): {reason}. "
            "The result up to that point is in the exception's .partial attribute; "
            "try a smaller dt, the rk4 integrator, or smaller gains."
        )
