"""The cerebellar patient: tacit learning impaired by degrees, measured as Bastian et al. (1996).

The paper likens feedback-only control to cerebellar ataxia and tacit learning
to healthy subjects (its discussion, after Bastian et al. 1996). This
experiment makes the likeness a scale: the learning gain ``C`` of eq. 2 is
scaled by a *learning level* ``s`` from 1 (the paper's ``C = 0.15 1/s``, the
"healthy" learner) down to 0 (eq. 1, feedback only: the "patient"; tacit
learning with ``C = 0`` is eq. 1 exactly, so that level runs
:class:`~tacitarm.FeedbackController`). Every level runs the paper's vertical
reaching task with the same feedback gains, load and duration, and is measured
over its last whole cycle (its per-cycle series are kept too) with Bastian's
measures:

Hand-path curvature
    ``path_deviation``: the largest perpendicular distance of the hand from
    the target's line over the cycle, divided by the line's length [-] (the
    line and its length are those the recorded target runs along);
    ``path_length_ratio``: the hand's path length over the cycle divided by
    the target's (the target runs the line there and back each cycle) [-];
    ``path_straightness``: the fraction of the hand positions' variance along
    their own first principal axis [-] (1 for a straight path, whatever its
    direction; 1/2 for a circle).
Shoulder-elbow coordination
    The correlation of the shoulder and elbow angles over the cycle (the
    paper's measure, :func:`tacitarm.cycle_metrics`), and from
    :func:`tacitarm.metrics.synergy.synergy_metrics` the variance fraction of
    the first principal component of the shoulder-elbow angles
    (standardised, ``(1 + |r|) / 2``), of all joint angles and of all joint
    torques (covariance).
Torque decomposition
    :mod:`tacitarm.analysis.torques` over the last cycle: the RMS of the
    interaction and net torques, how the muscle torque opposes the interaction
    torque (correlation and slope with ``-interaction``), and what the
    feedforward carries (its within-cycle RMS against the interaction torque's,
    its mean against the torque that holds the arm against gravity).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tacitarm import _validation as v
from tacitarm._report import Report
from tacitarm.analysis.torques import decompose_torques, interaction_compensation
from tacitarm.metrics.cycles import cycle_metrics, segment_rows
from tacitarm.metrics.synergy import principal_components, synergy_metrics
from tacitarm.paper import PAPER_DURATION, paper_gains, paper_task
from tacitarm.result import SimulationResult
from tacitarm.simulation.batch import simulate_batch
from tacitarm.spec import RunSpec

__all__ = [
    "DEFAULT_LEVELS",
    "PER_CYCLE",
    "CerebellarResult",
    "cerebellar",
    "hand_path_measures",
]

#: Learning levels ``C / C_paper``, from healthy (1) to the feedback-only patient (0).
DEFAULT_LEVELS = tuple(round(1.0 - 0.1 * i, 10) for i in range(11))
#: The per-cycle series :class:`CerebellarResult` keeps for every level.
PER_CYCLE = (
    "error_rms",
    "energy",
    "share_ff",
    "path_deviation",
    "path_length_ratio",
    "path_straightness",
    "correlation",
    "se_angle_explained",
    "angle_explained",
    "torque_explained",
)
#: The joints of Bastian's analysis, shown in the torque figures.
BASTIAN_JOINTS = ("shoulder", "elbow")
_JOINT_KEYS = (
    "interaction_rms_{}_nm",
    "net_rms_{}_nm",
    "muscle_vs_interaction_corr_{}",
    "muscle_vs_interaction_slope_{}",
    "ff_vs_interaction_corr_{}",
    "ff_oscillation_rms_{}_nm",
    "ff_mean_{}_nm",
    "gravity_hold_{}_nm",
)


def hand_path_measures(result: SimulationResult) -> dict[str, np.ndarray]:
    """Per-cycle hand-path curvature of ``result`` (see the module docstring).

    Returns
    -------
    dict of str to ndarray
        ``path_deviation``, ``path_length_ratio`` and ``path_straightness``,
        each of shape ``(K,)`` [-], one entry per whole cycle; and ``line``,
        shape ``(2, 2)``, the two ends of the target's line [m].
    """
    bounds = segment_rows(result)
    target = np.asarray(result.target, dtype=float)
    hand = np.asarray(result.endpoint, dtype=float)
    mid = target.mean(axis=0)
    pc = principal_components(target)
    u = pc.loadings[0] if np.all(np.isfinite(pc.loadings[0])) else np.array([1.0, 0.0])
    proj = (target - mid) @ u
    lo, hi = float(proj.min()), float(proj.max())
    length = hi - lo
    line = np.stack([mid + lo * u, mid + hi * u])
    normal = np.array([-u[1], u[0]])
    dev = np.abs((hand - mid) @ normal)
    step_hand = np.linalg.norm(np.diff(hand, axis=0), axis=1)
    step_target = np.linalg.norm(np.diff(target, axis=0), axis=1)
    K = bounds.shape[0]
    out = {name: np.full(K, np.nan) for name in PER_CYCLE[3:6]}
    for c, (a, b) in enumerate(bounds):
        if length > 0:
            out["path_deviation"][c] = dev[a:b].max() / length
        travelled = step_target[a : b - 1].sum()
        if travelled > 0:
            out["path_length_ratio"][c] = step_hand[a : b - 1].sum() / travelled
    if K:
        idx = bounds[:, :1] + np.arange(int(bounds[0, 1] - bounds[0, 0]))[None, :]
        if np.all(bounds[:, 1] - bounds[:, 0] == bounds[0, 1] - bounds[0, 0]):
            out["path_straightness"] = principal_components(hand[idx]).explained
        else:
            out["path_straightness"] = np.array(
                [principal_components(hand[a:b]).explained[0] for a, b in bounds]
            )
    out["line"] = line
    return out


@dataclass(frozen=True)
class CerebellarResult(Report):
    """The impairment scale: one summary row and per-cycle series per learning level.

    Attributes
    ----------
    levels : ndarray, shape (L,)
        Learning levels ``C / C_paper`` [-], in the order run.
    rows : tuple of dict
        One per level, over the last whole cycle (see :meth:`to_json` for the keys).
    cycles : dict of str to ndarray
        Per-cycle series of :data:`PER_CYCLE`, each of shape ``(L, K)``.
    t_end : ndarray, shape (K,)
        End time of each cycle [s].
    paths : ndarray, shape (L, S, 2)
        The hand's path over the last cycle of each level [m].
    line : ndarray, shape (2, 2)
        The two ends of the target's line [m].
    torques : dict of str to ndarray
        Over the last cycle of each level, the parts ``net``, ``interaction``,
        ``gravity``, ``muscle`` and ``feedforward`` [N m], shape ``(L, S, n)``.
    t_cycle : ndarray, shape (S,)
        Time of the last cycle's samples from its start [s].
    joint_names : tuple of str
    settings : dict
        How the runs were made.
    """

    levels: np.ndarray
    rows: tuple[dict[str, Any], ...]
    cycles: dict[str, np.ndarray]
    t_end: np.ndarray
    paths: np.ndarray
    line: np.ndarray
    torques: dict[str, np.ndarray]
    t_cycle: np.ndarray
    joint_names: tuple[str, ...]
    settings: dict[str, Any]

    def __len__(self) -> int:
        return int(self.levels.shape[0])

    def index(self, level: float) -> int:
        """Index of learning level ``level`` [-]."""
        idx = np.flatnonzero(np.isclose(self.levels, level, rtol=0.0, atol=1e-9))
        if idx.size == 0:
            raise v.ParameterError(
                f"level must be one of the levels run {self.levels.tolist()}, got {level!r}"
            )
        return int(idx[0])

    def records(self) -> list[dict[str, Any]]:
        """The summary rows as plain dicts."""
        return [dict(r) for r in self.rows]

    def document(self) -> dict[str, Any]:
        """``settings``, ``rows`` (one per level) and ``cycles`` (per-cycle series).

        Row keys: ``level``, ``C_per_s``, ``controller``, ``status``,
        ``error_rms_m``, ``energy_j``, ``share_ff``, ``path_deviation``,
        ``path_length_ratio``, ``path_straightness``, ``correlation``,
        ``se_angle_explained``, ``angle_explained``, ``torque_explained``,
        ``angle_loadings``, ``torque_loadings`` and, per joint ``J`` of
        :data:`BASTIAN_JOINTS`: ``interaction_rms_J_nm``, ``net_rms_J_nm``,
        ``muscle_vs_interaction_corr_J``, ``muscle_vs_interaction_slope_J``,
        ``ff_vs_interaction_corr_J``, ``ff_oscillation_rms_J_nm``,
        ``ff_mean_J_nm`` and ``gravity_hold_J_nm``; :meth:`to_json` writes NaN as null.
        """
        cycles = {"t_end_s": self.t_end.tolist()}
        cycles |= {k: a.tolist() for k, a in self.cycles.items()}
        return {"settings": self.settings, "rows": self.records(), "cycles": cycles}


def _levels(levels: Sequence[float]) -> np.ndarray:
    try:
        arr = np.asarray([float(x) for x in levels], dtype=float)
    except (TypeError, ValueError):
        raise v.ParameterError(
            f"levels must be a sequence of numbers in [0, 1], got {levels!r}"
        ) from None
    if arr.size == 0 or not np.all(np.isfinite(arr)) or np.any((arr < 0) | (arr > 1)):
        raise v.ParameterError(f"levels must be numbers in [0, 1], at least one, got {levels!r}")
    if np.unique(arr).size != arr.size:
        raise v.ParameterError(f"levels must be distinct, got {levels!r}")
    return arr


def _spec(level: float, base: RunSpec) -> RunSpec:
    """The run of one learning level: tacit learning with ``level`` times the paper's C, or PD."""
    if level == 0.0:
        return base.replace(controller="pd")
    C = [level * c for c in paper_gains().C]
    return base.replace(controller="tacit", gains={"C": C})


def _summary(
    result: SimulationResult, level: float, controller: str, status: dict[str, Any]
) -> tuple[dict[str, Any], dict[str, np.ndarray], dict[str, Any]]:
    """Summary row, per-cycle series and last-cycle arrays of one level."""
    cm = cycle_metrics(result)
    syn = synergy_metrics(result)
    syn_se = synergy_metrics(result, joints=BASTIAN_JOINTS, standardise=True)
    hp = hand_path_measures(result)
    K = min(len(cm), len(syn))
    series = {
        "error_rms": cm.error_rms[:K],
        "energy": cm.energy[:K],
        "share_ff": cm.share_ff[:K],
        "path_deviation": hp["path_deviation"][:K],
        "path_length_ratio": hp["path_length_ratio"][:K],
        "path_straightness": hp["path_straightness"][:K],
        "correlation": cm.correlation[:K],
        "se_angle_explained": syn_se.angle_explained[:K],
        "angle_explained": syn.angle_explained[:K],
        "torque_explained": syn.torque_explained[:K],
    }
    names = tuple(result.arm.joint_names)
    row: dict[str, Any] = {
        "level": float(level),
        "C_per_s": float(level * paper_gains().C[0]),
        "controller": controller,
        "status": status.get("status", "ok") if status.get("status") != "ok" else result.status,
    }
    last = K - 1
    for key, arr in series.items():
        row[{"error_rms": "error_rms_m", "energy": "energy_j"}.get(key, key)] = (
            float(arr[last]) if K else float("nan")
        )
    row["angle_loadings"] = syn.angle_loadings[last].tolist() if K else None
    row["torque_loadings"] = syn.torque_loadings[last].tolist() if K else None
    arrays: dict[str, Any] = {"line": hp["line"], "t_end": np.asarray(cm.t_end[:K])}
    for joint in BASTIAN_JOINTS:
        for key in _JOINT_KEYS:
            row[key.format(joint)] = float("nan")
    if K:
        a, b = (int(x) for x in segment_rows(result)[last])
        dec = decompose_torques(result).rows(a, b)
        mus = interaction_compensation(dec, "muscle")
        ff = interaction_compensation(dec, "ff")
        for joint in BASTIAN_JOINTS:
            i = names.index(joint)
            row[f"interaction_rms_{joint}_nm"] = float(mus.interaction_rms[i])
            row[f"net_rms_{joint}_nm"] = float(mus.net_rms[i])
            row[f"muscle_vs_interaction_corr_{joint}"] = float(mus.correlation[i])
            row[f"muscle_vs_interaction_slope_{joint}"] = float(mus.slope[i])
            row[f"ff_vs_interaction_corr_{joint}"] = float(ff.correlation[i])
            row[f"ff_oscillation_rms_{joint}_nm"] = float(ff.signal_rms[i])
            row[f"ff_mean_{joint}_nm"] = float(ff.signal_mean[i])
            row[f"gravity_hold_{joint}_nm"] = float(ff.gravity_hold[i])
        arrays |= {
            "path": np.asarray(result.endpoint[a:b]),
            "t_cycle": np.asarray(result.t[a:b]) - result.t[a],
            "net": dec.net,
            "interaction": dec.interaction,
            "gravity": dec.gravity,
            "muscle": dec.muscle,
            "feedforward": dec.muscle_ff,
        }
    return row, series, arrays


def cerebellar(
    levels: Sequence[float] = DEFAULT_LEVELS,
    duration: float = PAPER_DURATION,
    load: float = 0.5,
    *,
    engine: str = "native",
    integrator: str = "semi_implicit_euler",
    dt: float = 1e-3,
    com: str = "de_leva",
    progress: Callable[[str], None] | None = None,
) -> CerebellarResult:
    """Run the impairment scale: one run per learning level, all in one batch.

    Parameters
    ----------
    levels : sequence of float
        Learning levels ``C / C_paper`` in [0, 1], distinct (default: 1, 0.9, ..., 0).
    duration : float
        Length of each run [s] (the paper's 70 s); at least one whole cycle (2 s).
    load : float
        Hand load as the paper states it [kg] (simulated at 30 %, like the arm).
    engine, integrator, dt
        As for :func:`tacitarm.simulate`.
    com : {"de_leva", "mid"}
        Centres of mass of the arm (see :func:`~tacitarm.paper.setup.paper_arm`).
    progress : callable, optional
        Called with a line of text before the batch and after each level's analysis.

    Returns
    -------
    CerebellarResult
        The runs' health is in each row's ``status``; nothing is warned.
    """

    lv = _levels(levels)
    duration = v.real("duration [s]", duration, positive=True)
    load = v.real("load [kg]", load, nonnegative=True)
    task = paper_task()
    if duration < 1.0 / task.frequency:
        raise v.ParameterError(
            f"duration [s] must cover at least one whole cycle ({1.0 / task.frequency:g} s), "
            f"got {duration!r}"
        )
    base = RunSpec(
        com=com,
        load_kg=load,
        duration_s=duration,
        dt_s=dt,
        integrator=integrator,
        engine=engine,
        record="full",
    )
    specs = [
        _spec(float(s), base).replace(labels={"experiment": "cerebellar", "level": float(s)})
        for s in lv
    ]
    runs = [sp.to_run() for sp in specs]
    arm = runs[0].arm
    if progress:
        progress(f"cerebellar: {len(runs)} levels x {duration:g} s at {load:g} kg on {engine}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", v.TacitarmWarning)
        batch = simulate_batch(runs, record="full")
    rows, all_series, all_arrays = [], [], []
    results = batch.results or ()
    for s, sp, res, st in zip(lv, specs, results, batch.status, strict=True):
        name = sp.controller
        row, series, arrays = _summary(res, float(s), name, st)
        rows.append(row)
        all_series.append(series)
        all_arrays.append(arrays)
        if progress:
            progress(
                f"cerebellar: level {s:.2f} ({name}): error {1e3 * row['error_rms_m']:.1f} mm, "
                f"path deviation {100 * row['path_deviation']:.1f} %"
            )
    K = min(len(sr["error_rms"]) for sr in all_series)
    cycles = {k: np.stack([sr[k][:K] for sr in all_series]) for k in PER_CYCLE}
    with_cycle = [a for a in all_arrays if "path" in a]
    S = min((a["path"].shape[0] for a in with_cycle), default=0)
    n = arm.n_joints
    paths = np.full((len(lv), S, 2), np.nan)
    torques = {
        k: np.full((len(lv), S, n), np.nan)
        for k in ("net", "interaction", "gravity", "muscle", "feedforward")
    }
    t_cycle = np.zeros(S)
    for i, a in enumerate(all_arrays):
        if "path" not in a:
            continue
        paths[i] = a["path"][:S]
        for k in torques:
            torques[k][i] = a[k][:S]
        t_cycle = a["t_cycle"][:S]
    t_end = next(a["t_end"][:K] for a in all_arrays if a["t_end"].shape[0] >= K)
    settings = {
        "experiment": "cerebellar",
        "levels": lv.tolist(),
        "C_paper_per_s": float(paper_gains().C[0]),
        "duration_s": duration,
        "load_kg": load,
        "simulated_load_kg": float(arm.load_mass),
        "engine": engine,
        "integrator": integrator,
        "dt_s": float(dt),
        "com": com,
        "task": task.to_dict(),
        "gains": paper_gains().to_dict(),
    }
    return CerebellarResult(
        levels=lv,
        rows=tuple(rows),
        cycles=cycles,
        t_end=t_end,
        paths=paths,
        line=all_arrays[0]["line"],
        torques=torques,
        t_cycle=t_cycle,
        joint_names=tuple(arm.joint_names),
        settings=settings,
    )
