"""Synergy beyond one correlation: principal components of each cycle's joint motion.

For every whole cycle (or trial) of a run, the joint angles [rad] and the
joint torques [N m] over the cycle are centred on their means and decomposed
by one singular value decomposition (batched over cycles with numpy). The
first principal component (PC) gives

``explained``
    The fraction of the cycle's total variance along the first PC,
    ``s_1^2 / sum_k s_k^2`` [-]: 1 when the joints move (or the torques vary)
    in a fixed ratio, a one-dimensional synergy; ``1 / m`` for ``m``
    uncorrelated joints of equal variance.
``loadings``
    The first PC, a unit vector over the joints [-]; its sign is fixed so that
    its largest-magnitude entry is positive (on a tie, the first of them).

The paper's measure, the correlation of the shoulder and elbow angles, is the
two-joint special case: for two standardised signals with correlation ``r``
the first PC explains ``(1 + |r|) / 2``.

By default the PCA is of the covariance (the raw, centred signals, so a joint
that moves more weighs more); ``standardise=True`` divides each joint's signal
by its standard deviation over the cycle first (the PCA of the correlation
matrix; a joint that does not vary then gives NaN).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tacitarm import _validation as v
from tacitarm.metrics.cycles import segment_rows
from tacitarm.result import SimulationResult

__all__ = [
    "TORQUES",
    "PrincipalComponents",
    "SynergyMetrics",
    "principal_components",
    "synergy_metrics",
]

#: Which torque :func:`synergy_metrics` analyses: the applied (FB + FF), FB or FF torque.
TORQUES = ("applied", "feedback", "feedforward")


@dataclass(frozen=True)
class PrincipalComponents:
    """First principal component of a batch of segments.

    Attributes
    ----------
    explained : ndarray, shape (K,)
        Variance fraction along the first PC [-] (NaN where the segment does not vary).
    loadings : ndarray, shape (K, m)
        The first PC of each segment, unit length [-] (NaN where it does not vary).
    variance : ndarray, shape (K,)
        Total variance of each segment, summed over the columns (in the data's
        unit squared, or [-] when standardised).
    """

    explained: np.ndarray
    loadings: np.ndarray
    variance: np.ndarray


def _fix_sign(vecs: np.ndarray) -> np.ndarray:
    """Flip each row so that its largest-magnitude entry is positive."""
    idx = np.argmax(np.abs(vecs), axis=1)
    sign = np.sign(vecs[np.arange(vecs.shape[0]), idx])
    sign[sign == 0] = 1.0
    return vecs * sign[:, None]


def principal_components(
    segments: np.ndarray, *, standardise: bool = False
) -> PrincipalComponents:
    """First principal component of each segment of a batch, by one batched SVD.

    Parameters
    ----------
    segments : array_like, shape (K, L, m) or (L, m)
        ``K`` segments of ``L`` samples of ``m`` signals (a 2-D array is one segment).
    standardise : bool
        Divide each centred signal by its standard deviation first.

    Returns
    -------
    PrincipalComponents
    """
    x = np.asarray(segments, dtype=float)
    if x.ndim == 2:
        x = x[None]
    if x.ndim != 3 or x.shape[1] < 2 or x.shape[2] < 1:
        raise v.ParameterError(
            "segments must have shape (K, L, m) or (L, m) with L >= 2 samples and m >= 1 "
            f"signals, got shape {np.shape(segments)}"
        )
    if not np.all(np.isfinite(x)):
        raise v.ParameterError("segments must be finite (no NaN or inf)")
    xc = x - x.mean(axis=1, keepdims=True)
    n_samples = x.shape[1]
    if standardise:
        sd = np.sqrt(np.einsum("kli,kli->ki", xc, xc) / n_samples)
        flat_signal = sd <= 1e-12 * np.maximum(np.max(np.abs(x), axis=1), 1e-300)
        bad = np.any(flat_signal, axis=1)
        xc = xc / np.where(flat_signal, 1.0, sd)[:, None, :]
        xc[bad] = 0.0
    else:
        bad = np.zeros(x.shape[0], dtype=bool)
    s, vt = np.linalg.svd(xc, full_matrices=False)[1:]
    s2 = s**2
    total = s2.sum(axis=1)
    scale = np.einsum("kli,kli->k", x, x)
    flat = bad | (total <= 1e-24 * np.maximum(scale, 1e-300))
    with np.errstate(invalid="ignore", divide="ignore"):
        explained = np.where(flat, np.nan, s2[:, 0] / total)
    loadings = _fix_sign(vt[:, 0, :])
    loadings[flat] = np.nan
    variance = np.where(bad, np.nan, total / n_samples)
    return PrincipalComponents(explained, loadings, variance)


@dataclass(frozen=True)
class SynergyMetrics:
    """Principal components of the joint angles and torques, one row per cycle.

    Attributes
    ----------
    t_end : ndarray, shape (K,)
        End time of each cycle [s].
    joints : tuple of int
        The joints analysed (columns of the loadings).
    joint_names : tuple of str
        Their names.
    angle_explained : ndarray, shape (K,)
        Variance fraction of the joint angles along their first PC [-].
    angle_loadings : ndarray, shape (K, m)
        First PC of the joint angles [-].
    angle_variance : ndarray, shape (K,)
        Total variance of the joint angles [rad^2] ([-] when standardised).
    torque_explained : ndarray, shape (K,)
        Variance fraction of the joint torques along their first PC [-].
    torque_loadings : ndarray, shape (K, m)
        First PC of the joint torques [-].
    torque_variance : ndarray, shape (K,)
        Total variance of the joint torques [N^2 m^2] ([-] when standardised).
    torque : str
        Which torque: ``"applied"``, ``"feedback"`` or ``"feedforward"``.
    standardise : bool
        Whether each signal was divided by its standard deviation.
    """

    t_end: np.ndarray
    joints: tuple[int, ...]
    joint_names: tuple[str, ...]
    angle_explained: np.ndarray
    angle_loadings: np.ndarray
    angle_variance: np.ndarray
    torque_explained: np.ndarray
    torque_loadings: np.ndarray
    torque_variance: np.ndarray
    torque: str
    standardise: bool

    def __post_init__(self) -> None:
        for name in (
            "t_end",
            "angle_explained",
            "angle_loadings",
            "angle_variance",
            "torque_explained",
            "torque_loadings",
            "torque_variance",
        ):
            getattr(self, name).setflags(write=False)

    def __len__(self) -> int:
        return int(self.t_end.shape[0])

    def to_dict(self) -> dict:
        """Plain JSON-ready lists (NaN as ``None``)."""

        def listed(a: np.ndarray):
            return np.where(np.isfinite(a), a, np.nan).astype(object).tolist()

        out = {
            "joints": list(self.joint_names),
            "torque": self.torque,
            "standardise": self.standardise,
        }
        for name in (
            "t_end",
            "angle_explained",
            "angle_loadings",
            "angle_variance",
            "torque_explained",
            "torque_loadings",
            "torque_variance",
        ):
            out[name] = _none_for_nan(listed(getattr(self, name)))
        return out


def _none_for_nan(x):
    if isinstance(x, list):
        return [_none_for_nan(e) for e in x]
    return None if isinstance(x, float) and not np.isfinite(x) else x


def _joints(result: SimulationResult, joints: Sequence[int | str] | None) -> tuple[int, ...]:
    names = tuple(result.arm.joint_names)
    if joints is None:
        return tuple(range(len(names)))
    out = []
    for j in joints:
        if isinstance(j, str):
            out.append(names.index(v.choice("joint", j, names)))
        elif isinstance(j, int | np.integer) and not isinstance(j, bool) and 0 <= j < len(names):
            out.append(int(j))
        else:
            raise v.ParameterError(
                f"joints must be indices in [0, {len(names)}) or names in {list(names)}, got {j!r}"
            )
    if len(out) == 0 or len(set(out)) != len(out):
        raise v.ParameterError(f"joints must be distinct and at least one, got {list(joints)!r}")
    return tuple(out)


def _by_segment(x: np.ndarray, bounds: np.ndarray, standardise: bool) -> PrincipalComponents:
    lengths = bounds[:, 1] - bounds[:, 0]
    m = x.shape[1]
    if bounds.shape[0] == 0:
        empty = np.zeros(0)
        return PrincipalComponents(empty, np.zeros((0, m)), empty)
    if np.all(lengths == lengths[0]):
        idx = bounds[:, :1] + np.arange(lengths[0])[None, :]
        return principal_components(x[idx], standardise=standardise)
    parts = [principal_components(x[a:b], standardise=standardise) for a, b in bounds]
    return PrincipalComponents(
        np.concatenate([p.explained for p in parts]),
        np.concatenate([p.loadings for p in parts]),
        np.concatenate([p.variance for p in parts]),
    )


def synergy_metrics(
    result: SimulationResult,
    *,
    joints: Sequence[int | str] | None = None,
    torque: str = "applied",
    standardise: bool = False,
    period: float | None = None,
) -> SynergyMetrics:
    """Per-cycle principal components of the joint angles and joint torques of ``result``.

    Parameters
    ----------
    result : SimulationResult
        A recorded run (any controller; ``record="full"`` or ``"every:K"``).
    joints : sequence of int or str, optional
        The joints to include (indices or names); all by default. ``("shoulder",
        "elbow")`` gives the paper's shoulder-elbow plane.
    torque : {"applied", "feedback", "feedforward"}
        The torque analysed: applied (feedback plus feedforward), feedback or
        feedforward.
    standardise : bool
        PCA of the correlation instead of the covariance (see the module docstring).
    period : float, optional
        Cut the run into cycles of this length [s] instead of the task's own
        segments (as for :func:`tacitarm.metrics.cycles.segment_rows`).

    Returns
    -------
    SynergyMetrics
        One row per whole cycle; a trailing partial cycle is left out.
    """

    if not isinstance(result, SimulationResult):
        raise v.ParameterError(f"result must be a SimulationResult, got {type(result).__name__}")
    torque = v.choice("torque", torque, TORQUES)
    if not isinstance(standardise, bool | np.bool_):
        raise v.ParameterError(f"standardise must be True or False, got {standardise!r}")
    cols = _joints(result, joints)
    bounds = segment_rows(result, period)
    tau = {"applied": result.tau, "feedback": result.tau_fb, "feedforward": result.tau_ff}[torque]
    angles = _by_segment(np.asarray(result.q)[:, cols], bounds, bool(standardise))
    torques = _by_segment(np.asarray(tau)[:, cols], bounds, bool(standardise))
    names = tuple(result.arm.joint_names[c] for c in cols)
    return SynergyMetrics(
        t_end=bounds[:, 1].astype(float) * result.sample_dt,
        joints=cols,
        joint_names=names,
        angle_explained=angles.explained,
        angle_loadings=angles.loadings,
        angle_variance=angles.variance,
        torque_explained=torques.explained,
        torque_loadings=torques.loadings,
        torque_variance=torques.variance,
        torque=torque,
        standardise=bool(standardise),
    )
