"""The claims of the paper's discussion: the contrast with FEL and the cerebellar patient."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tacitarm import _validation as v
from tacitarm.experiments._claim_rules import (
    _BASTIAN,
    _TEXTS,
    CerebellarLike,
    Claim,
    ContrastsLike,
    _claim,
    _pct,
    _rel,
)


# --- the paper's discussion: the contrast with FEL -----------------------------------
def _contrast_rows(contrasts: ContrastsLike, controller: str) -> dict[float, dict[str, Any]]:
    """``load -> row`` of ``controller`` in the contrasts (empty when it did not run)."""
    return {float(r["load_kg"]): r for r in contrasts.rows if r.get("controller") == controller}


def _needed_rows(contrasts: ContrastsLike) -> tuple[list[float], dict, dict]:
    loads = [float(x) for x in contrasts.loads]
    tacit, fel = _contrast_rows(contrasts, "tacit"), _contrast_rows(contrasts, "fel_ik")
    ran = sorted({(r.get("controller"), float(r["load_kg"])) for r in contrasts.rows})
    if not loads or any(ld not in tacit or ld not in fel for ld in loads):
        raise v.ParameterError(
            "contrasts must hold a 'tacit' and a 'fel_ik' run at each of its loads "
            f"{loads} for the FEL claims; got (controller, load_kg) {ran}"
        )
    return loads, tacit, fel


def _adaptability(contrasts: ContrastsLike) -> Claim:
    loads, tacit, fel = _needed_rows(contrasts)
    parts, slack = [], math.inf
    for load in loads:
        t, f = tacit[load], fel[load]
        err = float(t["error_rms_m"] / f["error_rms_m"])
        ct, cf = t.get("cycles_to_learn"), f.get("cycles_to_learn")
        cyc = math.inf if ct is None or cf is None else float(ct / cf)
        slack = min(slack, 2.0 - err, 2.0 - cyc)
        parts.append(
            f"{load:g} kg: error tacit {t['error_first_m']:.3f} -> {t['error_rms_m']:.4f} m, "
            f"FEL (a) {f['error_first_m']:.3f} -> {f['error_rms_m']:.4f} m (tacit x{err:.0f}); "
            f"cycles to learn tacit {ct}, FEL (a) {cf}"
        )
    return _claim(
        "adaptability-similar-to-fel",
        _TEXTS["adaptability-similar-to-fel"],
        "'an optimal control paradigm in motor learning which has adaptability similar to "
        "FEL' (sec. 1)",
        "; ".join(parts),
        slack,
        0.4,
        "at every load of the contrast, tacit learning's last-cycle error is at most twice "
        "FEL (a)'s and it learns (cycles until its error stays within 10 % of the way from "
        "the first to the final error) in at most twice FEL (a)'s cycles; marginal within "
        "0.4 of either factor",
    )


def _fel_energy(contrasts: ContrastsLike) -> Claim:
    loads, tacit, fel = _needed_rows(contrasts)
    parts, slack = [], math.inf
    for load in loads:
        et, ef = float(tacit[load]["energy_j"]), float(fel[load]["energy_j"])
        d = _rel(et, ef)
        slack = min(slack, -d)
        parts.append(f"{load:g} kg: tacit {et:.2f} J, FEL (a) {ef:.2f} J (tacit {_pct(d)})")
    return _claim(
        "fel-no-energy-optimisation",
        _TEXTS["fel-no-energy-optimisation"],
        "FEL 'does not provide a mechanism that can systematically improve performance toward "
        "optimal solutions such as minimizing total energy' and needs 'cost function based "
        "optimization' for optimality; tacit learning provides such a process (sec. 1, 2.2, 4)",
        "last cycle, " + "; ".join(parts),
        slack,
        0.05,
        "at every load of the contrast, tacit learning's last-cycle energy is at most that of "
        "FEL (a), FEL tracking a joint plan made by inverse kinematics with a null-space pull "
        "to the neutral posture (no cost function, no optimisation); marginal when below it "
        "by less than 5 %",
    )


def _fel_optimal(contrasts: ContrastsLike) -> Claim | None:
    tacit, opt = _contrast_rows(contrasts, "tacit"), _contrast_rows(contrasts, "fel_optimal")
    loads = [float(ld) for ld in contrasts.loads if float(ld) in opt and float(ld) in tacit]
    if not loads:
        return None
    parts, slack = [], math.inf
    for load in loads:
        et, eo = float(tacit[load]["energy_j"]), float(opt[load]["energy_j"])
        d = _rel(et, eo)
        slack = min(slack, 0.10 - abs(d))
        parts.append(f"{load:g} kg: tacit {et:.2f} J, FEL (b) {eo:.2f} J (tacit {_pct(d)})")
    return _claim(
        "tacit-energy-near-fel-optimal",
        _TEXTS["tacit-energy-near-fel-optimal"],
        "FEL needs 'cost function based optimization' for optimality (sec. 1); tacit learning's "
        "energy is 'similar' to that of model-based optimisation (sec. 3.4, 4)",
        "last cycle, " + "; ".join(parts),
        slack,
        0.02,
        "at every load where FEL (b) ran, tacit learning's last-cycle energy within 10 % of "
        "FEL (b)'s, FEL tracking the minimum-energy periodic optimum (model-based, casadi); "
        "marginal beyond 8 %",
    )


# --- the paper's discussion: the cerebellar patient -------------------------------------
def _level(cerebellar: CerebellarLike, level: float) -> int:
    idx = np.flatnonzero(np.isclose(np.asarray(cerebellar.levels, dtype=float), level, atol=1e-9))
    if idx.size == 0:
        raise v.ParameterError(
            "cerebellar must include the learning levels 1 (the paper's C) and 0 (feedback "
            f"only) for the patient claims; got levels {np.asarray(cerebellar.levels).tolist()}"
        )
    return int(idx[0])


def interaction_cancelled(cerebellar: CerebellarLike, level: float = 1.0) -> dict[str, float]:
    """How much of the interaction torque's variance the feedforward cancels, per joint.

    ``1 - var(interaction + ff) / var(interaction)`` over the last cycle of
    learning level ``level`` of the cerebellar scale (see
    :class:`tacitarm.analysis.torques.Compensation`): 1 when the feedforward
    cancels it, 0 when it does nothing, negative when it adds to it.

    Parameters
    ----------
    cerebellar : CerebellarResult
        From :func:`tacitarm.experiments.cerebellar.cerebellar`.
    level : float
        A learning level that was run [-].

    Returns
    -------
    dict
        Joint name -> fraction [-] (NaN where the interaction torque is constant).
    """
    i = _level(cerebellar, level)
    inter = np.asarray(cerebellar.torques["interaction"][i], dtype=float)
    ff = np.asarray(cerebellar.torques["feedforward"][i], dtype=float)
    out = {}
    for j, name in enumerate(cerebellar.joint_names):
        x = inter[:, j]
        var = float(np.var(x))
        out[name] = float(1.0 - np.var(x + ff[:, j]) / var) if var > 0 else math.nan
    return out


def _both(row: dict[str, Any], key: str, fmt: str) -> str:
    return " / ".join(format(float(row[key.format(j)]), fmt) for j in _BASTIAN)


def _cerebellar_claims(cerebellar: CerebellarLike) -> list[Claim]:
    h, p = _level(cerebellar, 1.0), _level(cerebellar, 0.0)
    healthy, patient = cerebellar.rows[h], cerebellar.rows[p]
    load = float(cerebellar.settings.get("load_kg", math.nan))
    c_h = f"C = {float(healthy.get('C_per_s', math.nan)):g} 1/s"
    where = f"tacit learning ({c_h}, the paper's), {load:g} kg, last cycle"
    out = []

    devs = [
        abs(_rel(float(healthy[f"ff_mean_{j}_nm"]), float(healthy[f"gravity_hold_{j}_nm"])))
        for j in _BASTIAN
    ]
    out.append(
        _claim(
            "ff-compensates-gravity",
            _TEXTS["ff-compensates-gravity"],
            "the FF torque pattern 'compensates for gravity and the interaction torques' "
            "(sec. 3.2, Fig. 6)",
            f"{where}: mean FF torque {_both(healthy, 'ff_mean_{}_nm', '.3f')} N m, mean "
            f"torque holding the arm against gravity {_both(healthy, 'gravity_hold_{}_nm', '.3f')}"
            f" N m (shoulder / elbow)",
            0.10 - max(devs),
            0.05,
            "at the shoulder and the elbow, tacit learning's mean last-cycle FF torque is within "
            "10 % of the mean torque that holds the arm against gravity; marginal beyond 5 %",
        )
    )

    cancelled = interaction_cancelled(cerebellar, 1.0)
    slack = min(cancelled[j] - 0.5 for j in _BASTIAN)
    out.append(
        _claim(
            "ff-compensates-interaction",
            _TEXTS["ff-compensates-interaction"],
            "'finding a way to compensate the interaction torques' (sec. 1); the FF 'compensates "
            "for gravity and the interaction torques' (sec. 3.2), like the prediction that "
            "Bastian et al. (1996) find missing in cerebellar patients (sec. 4)",
            f"{where}, shoulder / elbow: the FF cancels "
            + " / ".join(f"{100 * cancelled[j]:+.1f} %" for j in _BASTIAN)
            + " of the interaction torque's variance (negative: adds to it); correlation of "
            "FF with -interaction "
            f"{_both(healthy, 'ff_vs_interaction_corr_{}', '+.2f')}; FF within-cycle RMS "
            f"{_both(healthy, 'ff_oscillation_rms_{}_nm', '.4f')} N m against the interaction "
            f"torque's {_both(healthy, 'interaction_rms_{}_nm', '.3f')} N m; the whole muscle "
            f"torque's correlation with -interaction "
            f"{_both(healthy, 'muscle_vs_interaction_corr_{}', '+.2f')}",
            slack,
            0.1,
            "tacit learning's last-cycle FF torque removes at least half the interaction "
            "torque's variance (1 - var(interaction + FF) / var(interaction) >= 0.5) at the "
            "shoulder and at the elbow; marginal below 0.6",
        )
    )

    dev_h, dev_p = float(healthy["path_deviation"]), float(patient["path_deviation"])
    scale = ", ".join(
        f"{float(r['level']):g}: {100 * float(r['path_deviation']):.1f} %" for r in cerebellar.rows
    )
    out.append(
        _claim(
            "patient-curved-path",
            _TEXTS["patient-curved-path"],
            "cerebellar subjects show 'a curved endpoint trajectory' (Bastian et al. 1996), "
            "'equivalent to the results of (A) with only FB control' (sec. 4)",
            f"{load:g} kg, last cycle: largest distance of the hand from the target line over "
            f"its length, C = 0 {100 * dev_p:.1f} %, {c_h} {100 * dev_h:.1f} % (by level "
            f"C / C_paper {scale}); straightness (variance on the path's own first axis) "
            f"C = 0 {float(patient['path_straightness']):.3f}, {c_h} "
            f"{float(healthy['path_straightness']):.3f}; hand path length over the target's "
            f"C = 0 {float(patient['path_length_ratio']):.2f}, {c_h} "
            f"{float(healthy['path_length_ratio']):.2f}",
            _rel(dev_p, dev_h),
            0.10,
            "feedback only (C = 0)'s last-cycle hand-path deviation from the target line is "
            "above tacit learning's (the paper's C); marginal when by less than 10 %",
        )
    )

    r_h, r_p = float(healthy["correlation"]), float(patient["correlation"])
    scale = ", ".join(
        f"{float(r['level']):g}: {float(r['correlation']):+.2f}" for r in cerebellar.rows
    )
    out.append(
        _claim(
            "patient-lacks-coordination",
            _TEXTS["patient-lacks-coordination"],
            "cerebellar subjects show 'lack of coordination of the shoulder and elbow joints' "
            "(Bastian et al. 1996), as FB control does; able-bodied subjects correspond to tacit "
            "learning (sec. 4)",
            f"{load:g} kg, last cycle: shoulder-elbow correlation r by level C / C_paper {scale}; "
            f"error {c_h} {1e3 * float(healthy['error_rms_m']):.0f} mm, C = 0 "
            f"{1e3 * float(patient['error_rms_m']):.0f} mm",
            min(r_h - 0.5, 0.5 * r_h - abs(r_p)),
            0.1,
            "tacit learning's (the paper's C) last-cycle shoulder-elbow r is at least 0.5 and "
            "feedback only (C = 0)'s |r| is at most half of it; marginal when either holds by "
            "less than 0.1",
        )
    )
    return out
