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

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from tacitarm import _validation as v
from tacitarm.result import N_HEAD, SimulationResult, n_slots

__all__ = [
    "ENERGY_READINGS",
    "CycleMetrics",
    "accumulators",
    "cycle_metrics",
    "energy_per_cycle",
    "metrics_from_accumulators",
    "segment_rows",
]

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


def segment_rows(result: SimulationResult, period: float | None = None) -> np.ndarray:
    """Rows ``[start, stop)`` of the complete segments (cycles or trials) of ``result``.

    A segment cut short by the end of the recording is left out. With
    ``period`` [s] the run is cut into cycles of that length instead of the
    task's own segments.
    """
    stride = int(result.settings.get("record_stride", 1))
    dt = result.dt
    n_rows = result.t.shape[0]
    n_steps = n_rows * stride
    if period is not None:
        T = v.real("period [s]", period, positive=True)
        per = v.whole_steps(T, dt, minimum=2)
        if per is None:
            raise v.ParameterError(
                f"period [s] must be a whole number (>= 2) of steps of dt = {dt!r}, got {T!r}"
            )
        starts = np.arange(n_steps // per, dtype=np.int64) * per
        bounds = np.stack([starts, starts + per], axis=1)
    else:
        bounds = np.asarray(result.task.segment_bounds(n_steps, dt), dtype=np.int64)
    if stride > 1:
        if np.any(bounds % stride):
            raise v.ParameterError(
                f"the record stride of {stride} steps must divide every segment boundary "
                "to cut the recording into segments"
            )
        bounds = bounds // stride
    return bounds[bounds[:, 1] <= n_rows].reshape(-1, 2)


def accumulators(result: SimulationResult, period: float | None = None) -> np.ndarray:
    """The per-segment sums of :mod:`tacitarm.simulation._loopparts` from a recorded result.

    The same sums the compiled loop accumulates with ``record="cycles"``;
    :func:`metrics_from_accumulators` turns either into metrics, so that one
    formula serves both.
    """
    bounds = segment_rows(result, period)
    K, n = bounds.shape[0], result.n_joints
    acc = np.zeros((K, n_slots(n)))
    if K == 0:
        return acc
    lengths = bounds[:, 1] - bounds[:, 0]
    seg = np.repeat(np.arange(K), lengths)
    if np.all(bounds[1:, 0] == bounds[:-1, 1]):
        rows = slice(int(bounds[0, 0]), int(bounds[-1, 1]))
    else:
        rows = np.concatenate([np.arange(a, b) for a, b in bounds])
    offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]])

    def sums(x: np.ndarray) -> np.ndarray:
        return np.add.reduceat(x, offsets, axis=0)

    q, qd = result.q[rows], result.qd[rows]
    fb, ff = result.tau_fb[rows], result.tau_ff[rows]
    e = result.endpoint[rows] - result.target[rows]
    acc[:, 0] = lengths
    acc[:, 1] = sums((e * e).sum(axis=1))
    shift = result.q[bounds[:, 0]][:, :2]
    acc[:, 2:4] = shift
    x = q[:, 0] - shift[seg, 0]
    y = q[:, 1] - shift[seg, 1]
    acc[:, 4:9] = sums(np.stack([x, y, x * x, y * y, x * y], axis=1))
    for kind, tau in enumerate((fb + ff, fb, ff)):
        pw = tau * qd
        block = sums(np.stack([np.abs(pw), pw, tau * tau], axis=2))  # (K, n, 3)
        lo = N_HEAD + 3 * kind * n
        acc[:, lo : lo + 3 * n] = block.reshape(K, 3 * n)
    return acc


def _energy_from(acc: np.ndarray, kind: int, n: int, dt: float, reading: str) -> np.ndarray:
    """Energy per segment and joint ``(K, n)`` of torque ``kind`` (0 applied, 1 FB, 2 FF)."""
    lo = N_HEAD + 3 * kind * n
    block = acc[:, lo : lo + 3 * n].reshape(-1, n, 3)
    absw, net, sq = block[..., 0] * dt, block[..., 1] * dt, block[..., 2] * dt
    if reading == "abs_work":
        return 2.0 * math.pi * absw
    if reading == "abs_work_no_2pi":
        return absw
    if reading == "positive_work":
        return 2.0 * math.pi * 0.5 * (absw + net)
    if reading == "net_work":
        return 2.0 * math.pi * np.abs(net)
    return sq  # torque_squared


def _row_sums(x: np.ndarray) -> np.ndarray:
    """``x.sum(axis=1)`` for a few columns, one column at a time (the same sums, in
    the same order, without numpy's per-row cost of reducing a short axis)."""
    out = x[:, 0].copy()
    for j in range(1, x.shape[1]):
        out += x[:, j]
    return out


def _energies(acc: np.ndarray, n: int, dt: float, reading: str):
    """Per segment: energy per joint ``(K, n)``, and the FF and FB energies ``(K,)``."""
    return (
        _energy_from(acc, 0, n, dt, reading),
        _row_sums(_energy_from(acc, 2, n, dt, reading)),
        _row_sums(_energy_from(acc, 1, n, dt, reading)),
    )


def reading_energies(
    acc: np.ndarray, dt: float, energy: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Energy per segment of the applied, FF and FB torques in one reading, from the sums.

    The energy columns of :func:`metrics_from_accumulators` alone:
    ``(energy, energy_ff, energy_fb)``, each of shape ``(K,)`` [J] (or
    [N^2 m^2 s] for ``torque_squared``).
    """
    energy = v.choice("energy reading", energy, ENERGY_READINGS)
    acc = np.asarray(acc, dtype=float)
    e_joint, e_ff, e_fb = _energies(acc, (acc.shape[1] - N_HEAD) // 9, dt, energy)
    return _row_sums(e_joint), e_ff, e_fb


def metrics_from_accumulators(
    acc: np.ndarray, t_end: np.ndarray, dt: float, energy: str = "abs_work"
) -> CycleMetrics:
    """Per-segment metrics from the sums of the compiled loop (or of :func:`accumulators`).

    Parameters
    ----------
    acc : ndarray, shape (K, 9 + 9 n)
        The sums (layout in :mod:`tacitarm.simulation._loopparts`).
    t_end : ndarray, shape (K,)
        End time of each segment [s].
    dt : float
        Time between the summed samples [s].
    energy : str
        The energy reading.
    """
    energy = v.choice("energy reading", energy, ENERGY_READINGS)
    acc = np.asarray(acc, dtype=float)
    n = (acc.shape[1] - N_HEAD) // 9
    count = acc[:, 0]
    with np.errstate(invalid="ignore", divide="ignore"):
        error_rms = np.sqrt(acc[:, 1] / count)
        e_joint, e_ff, e_fb = _energies(acc, n, dt, energy)
        e_tot = _row_sums(e_joint)
        share_ff = np.where(e_tot > 0, e_ff / e_tot, np.nan)
        share_fb = np.where(e_tot > 0, e_fb / e_tot, np.nan)
        sa, sb, saa, sbb, sab = (acc[:, k] for k in range(4, 9))
        var_a = saa - sa * sa / count
        var_b = sbb - sb * sb / count
        cov = sab - sa * sb / count
        denom = np.sqrt(var_a * var_b)
        corr = np.where(denom > 0, cov / denom, np.nan)

    def variability(x: np.ndarray) -> np.ndarray:
        out = np.full_like(x, np.nan)
        out[1:] = np.abs(np.diff(x))
        return out

    return CycleMetrics(
        t_end=np.asarray(t_end, dtype=float),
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


def energy_per_cycle(
    result: SimulationResult,
    torque: str = "applied",
    reading: str = "abs_work",
    period: float | None = None,
) -> np.ndarray:
    """Energy per cycle (or trial) and joint, shape ``(K, n)`` [J].

    Parameters
    ----------
    torque : {"applied", "feedback", "feedforward"}
        Which torque's energy.
    reading : str
        One of :data:`ENERGY_READINGS`.
    period : float, optional
        Cycle length [s]; the task's own segments by default.
    """
    torque = v.choice("torque", torque, ("applied", "feedback", "feedforward"))
    reading = v.choice("energy reading", reading, ENERGY_READINGS)
    kind = {"applied": 0, "feedback": 1, "feedforward": 2}[torque]
    return _energy_from(
        accumulators(result, period), kind, result.n_joints, result.sample_dt, reading
    )


def cycle_metrics(
    result: SimulationResult,
    energy: str = "abs_work",
    period: float | None = None,
    joints: tuple[int, int] = (0, 1),
) -> CycleMetrics:
    """Per-segment error, energy, FF/FB shares, variability and joint synergy.

    Segments are the task's: reaching cycles for a periodic task, trials for
    a trial task (see :meth:`tacitarm.tasks.Task.segment_bounds`).

    Parameters
    ----------
    result : SimulationResult
        A run of at least one whole segment.
    energy : str
        The energy reading (see the module docstring), default ``"abs_work"``.
    period : float, optional
        Cycle length [s]; the task's own segments by default.
    joints : pair of int
        The joints whose angle correlation measures synergy (shoulder, elbow);
        only ``(0, 1)`` is accumulated by the compiled loop.

    Returns
    -------
    CycleMetrics
    """
    energy = v.choice("energy reading", energy, ENERGY_READINGS)
    n = result.n_joints
    for j in joints:
        if not 0 <= j < n:
            raise v.ParameterError(f"joints must be indices in [0, {n - 1}], got {joints!r}")
    bounds = segment_rows(result, period)
    if bounds.shape[0] < 1:
        span = result.t.shape[0] * result.sample_dt
        raise v.ParameterError(
            f"result must span at least one whole {result.task.segment_kind}, it spans {span:g} s"
        )
    if tuple(joints) != (0, 1):
        order = list(joints) + [k for k in range(n) if k not in joints]
        result = dataclasses.replace(result, q=result.q[:, order])
    acc = accumulators(result, period)
    t_end = bounds[:, 1] * result.sample_dt
    return metrics_from_accumulators(acc, t_end, result.sample_dt, energy)
