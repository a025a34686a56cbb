"""Per-cycle metrics of a reaching run: pure functions of a :class:`SimulationResult`.

A run is cut into whole reaching cycles of the task's period (2 s for the
paper's 0.5 Hz); cycle ``c`` (1-based) covers ``[(c - 1) T, c T)`` and is
labelled by its end time ``c T``, so the paper's row "t = 4 s" is the cycle
from 2 s to 4 s. A trailing partial cycle is left out.

Energy readings
---------------
The paper computes the energy of a cycle "by summing each joint energy
consumption 2 pi tau thetadot". The readings offered by name:

``"abs_work"`` (default)
    ``2 pi sum_i integral |tau_i thetadot_i| dt`` [J]: the reading that
    matches the paper's magnitudes.
``"abs_work_no_2pi"``
    ``sum_i integral |tau_i thetadot_i| dt`` [J], the plain absolute work.
``"positive_work"``
    ``2 pi sum_i integral max(tau_i thetadot_i, 0) dt`` [J]: only work done on the arm.
``"net_work"``
    ``2 pi sum_i |integral tau_i thetadot_i dt|`` [J]: the net work of each joint.
``"torque_squared"``
    ``sum_i integral tau_i^2 dt`` [N^2 m^2 s], the effort measure of optimal control.

The same reading is applied to the feedback and feedforward torques for the
FF and FB energies; their shares are each over the total, so they may add to
more than 100 % where the two parts work against each other (as the paper notes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tacitarm import _validation as v
from tacitarm.simulation.result import SimulationResult

__all__ = ["ENERGY_READINGS", "CycleMetrics", "cycle_metrics", "energy_per_cycle"]

ENERGY_READINGS = ("abs_work", "abs_work_no_2pi", "positive_work", "net_work", "torque_squared")


@dataclass(frozen=True)
class CycleMetrics:
    """One row per reaching cycle.

    Attributes
    ----------
    t_end : ndarray, shape (K,)
        End time of each cycle [s].
    error_rms : ndarray, shape (K,)
        RMS distance between endpoint and target over the cycle [m].
    energy, energy_ff, energy_fb : ndarray, shape (K,)
        Energy of the applied, feedforward and feedback torques [J].
    share_ff, share_fb : ndarray, shape (K,)
        ``energy_ff / energy`` and ``energy_fb / energy`` [-].
    energy_joint : ndarray, shape (K, n)
        Energy of the applied torque per joint [J].
    correlation : ndarray, shape (K,)
        Pearson correlation of the shoulder and elbow angles over the cycle [-].
    variability : dict of str to ndarray
        ``|x_k - x_(k-1)|`` for ``error_rms``, ``energy``, ``energy_ff`` and
        ``energy_fb`` (NaN for the first cycle).
    energy_reading : str
        Which reading of the energy was used (see the module docstring).
    """

    t_end: np.ndarray
    error_rms: np.ndarray
    energy: np.ndarray
    energy_ff: np.ndarray
    energy_fb: np.ndarray
    share_ff: np.ndarray
    share_fb: np.ndarray
    energy_joint: np.ndarray
    correlation: np.ndarray
    variability: dict[str, np.ndarray]
    energy_reading: str

    def __len__(self) -> int:
        return int(self.t_end.shape[0])

    def at(self, t_end: float) -> int:
        """Index of the cycle that ends at ``t_end`` [s]."""
        idx = np.flatnonzero(np.isclose(self.t_end, t_end, rtol=0.0, atol=1e-9))
        if idx.size == 0:
            raise v.ParameterError(
                f"t_end [s] must be one of the cycle ends {self.t_end.tolist()}, got {t_end!r}"
            )
        return int(idx[0])


def _cycles(result: SimulationResult, period: float | None) -> tuple[int, int]:
    T = result.task.period if period is None else v.real("period [s]", period, positive=True)
    per = round(T / result.dt)
    if per < 2 or abs(per * result.dt - T) > 1e-9 * T:
        raise v.ParameterError(
            f"period [s] must be a whole number (>= 2) of steps of dt = {result.dt!r}, got {T!r}"
        )
    return per, result.t.shape[0] // per


def _energy(tau: np.ndarray, qd: np.ndarray, dt: float, reading: str) -> np.ndarray:
    """Energy per cycle and joint, from arrays of shape (K, S, n)."""
    power = tau * qd
    if reading == "abs_work":
        return 2.0 * math.pi * np.abs(power).sum(axis=1) * dt
    if reading == "abs_work_no_2pi":
        return np.abs(power).sum(axis=1) * dt
    if reading == "positive_work":
        return 2.0 * math.pi * np.maximum(power, 0.0).sum(axis=1) * dt
    if reading == "net_work":
        return 2.0 * math.pi * np.abs(power.sum(axis=1) * dt)
    return (tau**2).sum(axis=1) * dt  # torque_squared


def energy_per_cycle(
    result: SimulationResult,
    torque: str = "applied",
    reading: str = "abs_work",
    period: float | None = None,
) -> np.ndarray:
    """Energy per cycle and joint, shape ``(K, n)`` [J].

    Parameters
    ----------
    torque : {"applied", "feedback", "feedforward"}
        Which torque's energy.
    reading : str
        One of :data:`ENERGY_READINGS`.
    period : float, optional
        Cycle length [s]; the task's period by default.
    """
    torque = v.choice("torque", torque, ("applied", "feedback", "feedforward"))
    reading = v.choice("energy reading", reading, ENERGY_READINGS)
    per, K = _cycles(result, period)
    tau = {"applied": result.tau, "feedback": result.tau_fb, "feedforward": result.tau_ff}[torque]
    n = result.n_joints
    shape = (K, per, n)
    return _energy(
        tau[: K * per].reshape(shape), result.qd[: K * per].reshape(shape), result.dt, reading
    )


def cycle_metrics(
    result: SimulationResult,
    energy: str = "abs_work",
    period: float | None = None,
    joints: tuple[int, int] = (0, 1),
) -> CycleMetrics:
    """Per-cycle error, energy, FF/FB shares, variability and joint synergy.

    Parameters
    ----------
    result : SimulationResult
        A run of at least one whole cycle.
    energy : str
        The energy reading (see the module docstring), default ``"abs_work"``.
    period : float, optional
        Cycle length [s]; the task's period by default.
    joints : pair of int
        The joints whose angle correlation measures synergy (shoulder, elbow).

    Returns
    -------
    CycleMetrics
    """
    per, K = _cycles(result, period)
    if K < 1:
        raise v.ParameterError(
            f"result must span at least one cycle of {per * result.dt:g} s, "
            f"it spans {result.t.shape[0] * result.dt:g} s"
        )
    n = result.n_joints
    for j in joints:
        if not 0 <= j < n:
            raise v.ParameterError(f"joints must be indices in [0, {n - 1}], got {joints!r}")
    sl = slice(0, K * per)
    err = np.linalg.norm(result.endpoint[sl] - result.target[sl], axis=1).reshape(K, per)
    error_rms = np.sqrt(np.mean(err**2, axis=1))
    e_joint = energy_per_cycle(result, "applied", energy, period)
    e_ff = energy_per_cycle(result, "feedforward", energy, period).sum(axis=1)
    e_fb = energy_per_cycle(result, "feedback", energy, period).sum(axis=1)
    e_tot = e_joint.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        share_ff = np.where(e_tot > 0, e_ff / e_tot, np.nan)
        share_fb = np.where(e_tot > 0, e_fb / e_tot, np.nan)
    a = result.q[sl, joints[0]].reshape(K, per)
    b = result.q[sl, joints[1]].reshape(K, per)
    a = a - a.mean(axis=1, keepdims=True)
    b = b - b.mean(axis=1, keepdims=True)
    denom = np.sqrt((a**2).sum(axis=1) * (b**2).sum(axis=1))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = np.where(denom > 0, (a * b).sum(axis=1) / denom, np.nan)

    def variability(x: np.ndarray) -> np.ndarray:
        out = np.full_like(x, np.nan)
        out[1:] = np.abs(np.diff(x))
        return out

    return CycleMetrics(
        t_end=(np.arange(K) + 1) * per * result.dt,
        error_rms=error_rms,
        energy=e_tot,
        energy_ff=e_ff,
        energy_fb=e_fb,
        share_ff=share_ff,
        share_fb=share_fb,
        energy_joint=e_joint,
        correlation=corr,
        variability={
            "error_rms": variability(error_rms),
            "energy": variability(e_tot),
            "energy_ff": variability(e_ff),
            "energy_fb": variability(e_fb),
        },
        energy_reading=energy,
    )
