"""The paper's claims, each checked against our results with its numbers and a verdict.

Every claim of Hayashibe & Shimoda (2014) that our runs can check is listed
here, including those that fail. Each is checked by a rule stated in words
and gets one of three verdicts:

``"reproduced"``
    The rule holds by at least its margin.
``"marginal"``
    The rule holds, but by less than its margin.
``"not reproduced"``
    The rule fails.

A rule is evaluated as a *slack*: how far it holds, in the unit the rule
names (points, fractions, degrees); it holds when the slack is >= 0 and is
marginal when ``0 <= slack < margin``. A rule with several parts (for example
one per load) takes the smallest slack of its parts.

Besides the paper's runs, two experiments check the claims of the paper's
discussion: the contrast with feedback-error learning
(:func:`tacitarm.experiments.contrasts.contrasts`: does tacit learning reach
energies that FEL cannot reach without a cost function?) and the cerebellar
patient scale (:func:`tacitarm.experiments.cerebellar.cerebellar`: does the
feedforward compensate the interaction torques, and does feedback-only control
look like Bastian et al.'s (1996) cerebellar patients?). Without them their
claims are listed by :func:`unchecked_claims`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from tacitarm import _validation as v
from tacitarm.metrics.cycles import CycleMetrics
from tacitarm.paper import PAPER_DURATION, START_POSTURE
from tacitarm.paper import published as paper
from tacitarm.result import SimulationResult

__all__ = [
    "CEREBELLAR_CLAIM_IDS",
    "CLAIM_IDS",
    "CONTRAST_CLAIM_IDS",
    "VERDICTS",
    "Claim",
    "Unchecked",
    "check_claims",
    "claims_to_json",
    "interaction_cancelled",
    "summary",
    "unchecked_claims",
]

#: The three verdicts, from best to worst.
VERDICTS = ("reproduced", "marginal", "not reproduced")

#: Time at which the start-up transient of the PD part is over [s] (the paper, sec. 3.3).
AFTER_TRANSIENT = 10.0


class PaperRunsLike(Protocol):
    """What :func:`check_claims` reads: the runs of :func:`.figures.run_paper`."""

    results: dict[tuple[str, float], SimulationResult]
    metrics: dict[tuple[str, float], CycleMetrics]
    directions: Sequence[tuple[SimulationResult, CycleMetrics]]


class Table2Like(Protocol):
    """What :func:`check_claims` reads of Table 2: its rows (see :mod:`.table2`)."""

    rows: list[dict[str, Any]]


class ContrastsLike(Protocol):
    """What :func:`check_claims` reads of the contrasts (see :mod:`.contrasts`)."""

    rows: list[dict[str, Any]]
    notes: list[str]

    @property
    def loads(self) -> tuple[float, ...]: ...


class CerebellarLike(Protocol):
    """What :func:`check_claims` reads of the cerebellar scale (see :mod:`.cerebellar`)."""

    levels: np.ndarray
    rows: tuple[dict[str, Any], ...]
    torques: dict[str, np.ndarray]
    joint_names: tuple[str, ...]
    settings: dict[str, Any]


@dataclass(frozen=True)
class Claim:
    """One claim: what the paper says, what we measured, the rule and the verdict.

    Attributes
    ----------
    id : str
        Stable slug, e.g. ``"fb-share-0kg"``.
    text : str
        The claim, in the paper's sense.
    paper : str
        The paper's number or statement, with its source (section, table, figure).
    ours : str
        Our numbers.
    verdict : str
        One of :data:`VERDICTS`.
    rule : str
        How the verdict is computed, in words, margin included.
    margin : float
        A rule that holds with a slack below this is ``"marginal"`` (in the unit of the rule).
    slack : float
        How far the rule holds (>= 0) or fails (< 0), in the unit of the rule.
    """

    id: str
    text: str
    paper: str
    ours: str
    verdict: str
    rule: str
    margin: float
    slack: float

    def to_dict(self) -> dict[str, str]:
        """The keys of ``claims.json``: id, claim, paper, ours, verdict, rule."""
        return {
            "id": self.id,
            "claim": self.text,
            "paper": self.paper,
            "ours": self.ours,
            "verdict": self.verdict,
            "rule": self.rule,
        }


@dataclass(frozen=True)
class Unchecked:
    """A claim that could not be checked in this run, and why."""

    id: str
    text: str
    reason: str


#: Ids of every claim, in the order of the report.
CLAIM_IDS = (
    "fb-share-0kg",
    "ff-share-0kg",
    "fb-share-0.5kg",
    "ff-share-0.5kg",
    "synergy-correlation",
    "joint-energy-shift",
    "convergence",
    "high-gain-similar-error",
    "high-gain-more-energy",
    "direction2-most-energy",
    "tacit-less-energy-than-pd-0.5kg",
    "tacit-error-below-pd",
    "tacit-error-falls-pd-flat",
    "pd-energy-constant",
    "tacit-energy-minimized",
    "energy-similar-fb-tacit",
    "optimum-energy",
    "direction2-converges",
    "ff-fb-shift-everywhere",
    "phase-form-similar-across-loads",
    "toward-neutral-posture",
    "ff-pattern-converges",
    "ff-compensates-gravity",
    "ff-compensates-interaction",
    "patient-curved-path",
    "patient-lacks-coordination",
    "adaptability-similar-to-fel",
    "fel-no-energy-optimisation",
    "tacit-energy-near-fel-optimal",
)

#: The claims checked from the contrast with feedback-error learning.
CONTRAST_CLAIM_IDS = (
    "adaptability-similar-to-fel",
    "fel-no-energy-optimisation",
    "tacit-energy-near-fel-optimal",
)
#: The claims checked from the cerebellar patient scale.
CEREBELLAR_CLAIM_IDS = (
    "ff-compensates-gravity",
    "ff-compensates-interaction",
    "patient-curved-path",
    "patient-lacks-coordination",
)
#: The joints of Bastian et al.'s (1996) analysis.
_BASTIAN = ("shoulder", "elbow")

_TEXTS = {
    "ff-compensates-gravity": "tacit learning's feedforward torque compensates for gravity",
    "ff-compensates-interaction": "tacit learning finds a way to compensate the interaction "
    "torques (its feedforward torque cancels them)",
    "patient-curved-path": "feedback-only control, like a cerebellar patient, gives a more "
    "curved endpoint path than tacit learning",
    "patient-lacks-coordination": "feedback-only control, like a cerebellar patient, lacks "
    "the shoulder-elbow coordination that tacit learning has",
    "adaptability-similar-to-fel": "tacit learning has adaptability similar to feedback-error "
    "learning (FEL)",
    "fel-no-energy-optimisation": "FEL without cost-function optimisation does not improve "
    "toward the energy optimum while tacit learning does: tacit needs no more energy than "
    "FEL (a)",
    "tacit-energy-near-fel-optimal": "without a cost function, tacit learning reaches the "
    "energy of FEL with cost-function based optimisation (FEL (b))",
}

_OPTIMUM_TEXT = "tacit learning's converged energy is similar to the model-based optimum"


def _verdict(slack: float, margin: float) -> str:
    if not math.isfinite(slack) or slack < 0.0:
        return VERDICTS[2]
    return VERDICTS[1] if slack < margin else VERDICTS[0]


def _claim(
    id: str, text: str, paper_: str, ours: str, slack: float, margin: float, rule: str
) -> Claim:
    slack = float(slack)
    return Claim(id, text, paper_, ours, _verdict(slack, margin), rule, margin, slack)


def _pct(x: float) -> str:
    return f"{100 * x:+.1f} %"


def _rel(a: float, b: float) -> float:
    """``a / b - 1``: how much ``a`` is above ``b`` (a fraction)."""
    return float(a / b - 1.0)


def _shares(metrics: dict[tuple[str, float], CycleMetrics]) -> list[Claim]:
    out = []
    for load in (0.0, 0.5):
        m = metrics[("tacit", load)]
        fb, ff = float(m.share_fb[-1]), float(m.share_ff[-1])
        pfb, pff = paper.FINAL_SHARES[load]["fb"], paper.FINAL_SHARES[load]["ff"]
        # points of share; the band is 4 (FB) or 3 (FF) points, marginal within 1 of its edge
        slack_fb = min(4.0 - 100 * abs(fb - pfb), 100 * (m.share_fb[0] - fb))
        out.append(
            _claim(
                f"fb-share-{load:g}kg",
                f"FB share falls to about {100 * pfb:.0f} % ({load:g} kg)",
                f"{100 * pfb:.0f} % (discussion, Table 1)",
                f"{100 * fb:.1f} % at 70 s (from {100 * m.share_fb[0]:.0f} %)",
                slack_fb,
                1.0,
                "within 4 points of the paper's share and below the first cycle's; marginal "
                "within 1 point of the band's edge",
            )
        )
        slack_ff = min(3.0 - 100 * abs(ff - pff), 100 * (ff - m.share_ff[0]))
        out.append(
            _claim(
                f"ff-share-{load:g}kg",
                f"FF share rises to about {100 * pff:.0f} % ({load:g} kg)",
                f"{100 * pff:.0f} % (discussion, Table 1)",
                f"{100 * ff:.1f} % at 70 s (from {100 * m.share_ff[0]:.0f} %)",
                slack_ff,
                1.0,
                "within 3 points of the paper's share and above the first cycle's; marginal "
                "within 1 point of the band's edge",
            )
        )
    return out


def _correlation(metrics) -> Claim:
    pd_r = [abs(float(metrics[("pd", ld)].correlation[-1])) for ld in (0.0, 0.5)]
    tc_r = [abs(float(metrics[("tacit", ld)].correlation[-1])) for ld in (0.0, 0.5)]
    slack = min(min(t - 0.5, t - 2 * p) for t, p in zip(tc_r, pd_r, strict=True))
    return _claim(
        "synergy-correlation",
        "shoulder-elbow correlation is low for PD and high for tacit learning",
        "low for PD, high for tacit (sec. 3.2, Fig. 5)",
        "|r| PD "
        + ", ".join(f"{x:.2f}" for x in pd_r)
        + "; tacit "
        + ", ".join(f"{x:.2f}" for x in tc_r)
        + " (0 / 0.5 kg, last cycle)",
        slack,
        0.1,
        "at each load, tacit's |r| above 0.5 and above twice PD's; marginal when it clears "
        "either by less than 0.1",
    )


def _joint_energy(metrics) -> Claim:
    m = metrics[("tacit", 0.5)]
    e0, e1 = m.energy_joint[m.at(AFTER_TRANSIENT)], m.energy_joint[-1]
    slack = min(_rel(e1[1], e0[1]), -_rel(e1[0], e0[0]))
    return _claim(
        "joint-energy-shift",
        "elbow energy rises while shoulder energy falls during learning (0.5 kg)",
        "elbow up, shoulder down (sec. 3.3, Fig. 7)",
        f"shoulder {e0[0]:.2f} -> {e1[0]:.2f} J ({_pct(_rel(e1[0], e0[0]))}), elbow "
        f"{e0[1]:.2f} -> {e1[1]:.2f} J ({_pct(_rel(e1[1], e0[1]))}) (10 s -> 70 s)",
        slack,
        0.05,
        "from the cycle ending at 10 s (after the start-up transient) to the last, the elbow's "
        "energy rises and the shoulder's falls; marginal when either changes by less than 5 %",
    )


def _convergence(metrics) -> Claim:
    worst, where = 0.0, ""
    for load in (0.0, 0.5):
        m = metrics[("tacit", load)]
        for key, x in (
            ("error_rms", m.error_rms),
            ("energy", m.energy),
            ("energy_ff", m.energy_ff),
            ("energy_fb", m.energy_fb),
        ):
            r = float(m.variability[key][-1] / x[-1])
            if r >= worst:
                worst, where = r, f"{key}, {load:g} kg"
    return _claim(
        "convergence",
        "error, energy and the FF/FB energies converge (variability towards 0)",
        "variability 0.0-0.02 at 70 s (Table 1)",
        f"largest last-cycle variability {100 * worst:.2f} % of its value ({where})",
        100 * (0.01 - worst),
        0.5,
        "tacit at both loads: every last-cycle variability below 1 % of its value; marginal "
        "above 0.5 %",
    )


def _high_gain(metrics) -> list[Claim]:
    err_parts, e_parts, err_slack, e_slack = [], [], math.inf, math.inf
    for load in (0.0, 0.5):
        hg, tc = metrics[("high_gain_pd", load)], metrics[("tacit", load)]
        ratio = float(hg.error_rms[-1] / tc.error_rms[-1])
        err_slack = min(err_slack, 2.0 - ratio)
        err_parts.append(
            f"{load:g} kg: HG {hg.error_rms[-1]:.3f} m, tacit "
            f"{tc.error_rms[-1]:.3f} m (x{ratio:.2f})"
        )
        d = _rel(hg.energy[-1], tc.energy[-1])
        e_slack = min(e_slack, d)
        e_parts.append(
            f"{load:g} kg: HG {hg.energy[-1]:.2f} J, tacit {tc.energy[-1]:.2f} J (HG {_pct(d)})"
        )
    p = paper.TABLE1
    perr = "; ".join(
        f"{ld:g} kg: HG {p[ld][PAPER_DURATION]['high_gain_pd'][0]:.3f} m, tacit "
        f"{p[ld][PAPER_DURATION]['tacit'][0][0]:.3f} m"
        for ld in (0.0, 0.5)
    )
    pen = "; ".join(
        f"{ld:g} kg: HG {p[ld][PAPER_DURATION]['high_gain_pd'][1]:.2f} J, tacit "
        f"{p[ld][PAPER_DURATION]['tacit'][1][0]:.2f} J"
        for ld in (0.0, 0.5)
    )
    return [
        _claim(
            "high-gain-similar-error",
            "high-gain PD (4 k) reaches an error of similar scale to tacit learning's",
            f"{perr} (sec. 3.3, Table 1)",
            "; ".join(err_parts),
            err_slack,
            0.4,
            "at both loads, HG's last-cycle error below twice tacit's; marginal above 1.6 times",
        ),
        _claim(
            "high-gain-more-energy",
            "high-gain PD needs more energy than tacit learning",
            f"{pen} (sec. 3.3, Table 1)",
            "; ".join(e_parts),
            e_slack,
            0.05,
            "at both loads, HG's last-cycle energy above tacit's; marginal when by less than 5 %",
        ),
    ]


def _directions(directions: Sequence[tuple[SimulationResult, CycleMetrics]]) -> list[Claim]:
    ms = [m for _, m in directions]
    energies = np.array([m.energy[-1] for m in ms])
    if len(ms) >= 2:
        others = np.delete(energies, 1)
        slack_e = _rel(energies[1], others.max())
    else:
        slack_e = -math.inf
    out = [
        _claim(
            "direction2-most-energy",
            "direction 2 needs the most energy (multidirectional reaching)",
            "direction 2 highest (sec. 3.3, Fig. 9)",
            ", ".join(
                f"direction {i + 1}: {m.energy[-1]:.2f} J, {m.error_rms[-1]:.3f} m"
                for i, m in enumerate(ms)
            ),
            slack_e,
            0.10,
            "tacit learning's last-cycle energy is largest for direction 2; marginal when less "
            "than 10 % above the next",
        )
    ]
    if len(ms) >= 2:
        m = ms[1]
        i_min = int(np.argmin(m.error_rms))
        var_e = float(m.variability["energy"][-1] / m.energy[-1])
        var_err = float(m.variability["error_rms"][-1] / m.error_rms[-1])
        growth = _rel(m.error_rms[-1], m.error_rms[i_min])
        # fractions: variability below 1 % and the last error within 10 % of the lowest
        slack = min(0.01 - var_e, 0.01 - var_err, 0.10 - growth)
        ours = (
            f"error {m.error_rms[i_min]:.3f} m at {m.t_end[i_min]:g} s (lowest) -> "
            f"{m.error_rms[-1]:.3f} m at {m.t_end[-1]:g} s; last-cycle variability "
            f"{100 * var_err:.1f} % (error), {100 * var_e:.1f} % (energy) of its value"
        )
    else:
        slack, ours = -math.inf, "no direction 2 run"
    out.append(
        _claim(
            "direction2-converges",
            "direction 2 converges too, with more energy than the others",
            "each direction learned, direction 2 with larger energy (sec. 3.3, Fig. 9)",
            ours,
            slack,
            0.005,
            "direction 2's last-cycle error and energy vary by less than 1 % of their value "
            "and its last error is within 10 % of its lowest; marginal within 0.5 points of a "
            "limit",
        )
    )
    return out


def _energy_vs_pd(metrics) -> list[Claim]:
    p = paper.TABLE1
    tc, pd = metrics[("tacit", 0.5)], metrics[("pd", 0.5)]
    d = _rel(tc.energy[-1], pd.energy[-1])
    pt, pp = p[0.5][PAPER_DURATION]["tacit"][1][0], p[0.5][PAPER_DURATION]["pd"][1]
    out = [
        _claim(
            "tacit-less-energy-than-pd-0.5kg",
            "with 0.5 kg, tacit learning uses less energy than PD",
            f"tacit {pt:.2f} J, PD {pp:.2f} J ({_pct(_rel(pt, pp))}) at 70 s (sec. 3.3, Table 1)",
            f"tacit {tc.energy[-1]:.2f} J, PD {pd.energy[-1]:.2f} J ({_pct(d)}) at 70 s",
            -d,
            0.05,
            "tacit's last-cycle energy below PD's at 0.5 kg; marginal when by less than 5 %",
        )
    ]
    parts, papers, slack = [], [], math.inf
    for load in (0.0, 0.5):
        t, q = metrics[("tacit", load)], metrics[("pd", load)]
        d = _rel(t.energy[-1], q.energy[-1])
        slack = min(slack, 0.15 - abs(d))
        parts.append(
            f"{load:g} kg: tacit {t.energy[-1]:.2f} J, PD {q.energy[-1]:.2f} J ({_pct(d)})"
        )
        pt, pp = p[load][PAPER_DURATION]["tacit"][1][0], p[load][PAPER_DURATION]["pd"][1]
        papers.append(f"{load:g} kg: {pt:.2f} J vs {pp:.2f} J ({_pct(_rel(pt, pp))})")
    out.append(
        _claim(
            "energy-similar-fb-tacit",
            "the absolute energy is not significantly different between PD feedback and tacit "
            "learning",
            "; ".join(papers) + " (sec. 3.3, Table 1)",
            "; ".join(parts),
            slack,
            0.05,
            "at both loads, tacit's last-cycle energy within 15 % of PD's (the paper's largest "
            "gap is 12 %); marginal beyond 10 %",
        )
    )
    return out


def _errors(metrics) -> list[Claim]:
    parts, slack = [], math.inf
    for load in (0.0, 0.5):
        t, q = metrics[("tacit", load)].error_rms[-1], metrics[("pd", load)].error_rms[-1]
        slack = min(slack, 1.0 - t / q)
        parts.append(f"{load:g} kg: tacit {t:.3f} m, PD {q:.3f} m")
    p = paper.TABLE1
    out = [
        _claim(
            "tacit-error-below-pd",
            "tacit learning tracks the target more accurately than PD at every load",
            "; ".join(
                f"{ld:g} kg: tacit {p[ld][PAPER_DURATION]['tacit'][0][0]:.3f} m, PD "
                f"{p[ld][PAPER_DURATION]['pd'][0]:.3f} m"
                for ld in (0.0, 0.5)
            )
            + " (Table 1)",
            "; ".join(parts),
            slack,
            0.2,
            "at both loads, tacit's last-cycle error below PD's; marginal when by less than 20 %",
        )
    ]
    parts, slack = [], math.inf
    for load in (0.0, 0.5):
        tm, pm = metrics[("tacit", load)], metrics[("pd", load)]
        te = np.array([tm.error_rms[tm.at(x)] for x in paper.TABLE1_TIMES])
        falls = float(np.min(-np.diff(te) / te[:-1]))  # smallest fall between Table 1 times
        third = float(1.0 / 3.0 - tm.error_rms[-1] / tm.error_rms[0])
        after = pm.error_rms[pm.at(AFTER_TRANSIENT) :]
        spread = float(np.ptp(after) / after.mean())
        # fractions; the smallest of: the falls, the third, and PD's 2 % band
        slack = min(slack, falls, third, 0.02 - spread)
        parts.append(
            f"{load:g} kg: tacit {tm.error_rms[0]:.3f} -> {tm.error_rms[-1]:.3f} m (smallest "
            f"fall between Table 1 times {100 * falls:.1f} %), PD spread after 10 s "
            f"{100 * spread:.2f} %"
        )
    out.append(
        _claim(
            "tacit-error-falls-pd-flat",
            "tacit learning's error is minimised during learning; PD's stays constant",
            "tacit falls at every time of Table 1, PD constant (sec. 3.3, Table 1)",
            "; ".join(parts),
            slack,
            0.01,
            "at both loads, tacit's error falls between each pair of Table 1 times and ends "
            "below a third of the first cycle's, and PD's error from 10 s on spreads by less "
            "than 2 % of its mean; marginal when any of these holds by less than 1 point",
        )
    )
    return out


def _energy_trends(metrics) -> list[Claim]:
    p = paper.TABLE1
    parts, slack = [], math.inf
    for load in (0.0, 0.5):
        m = metrics[("pd", load)]
        after = m.energy[m.at(20.0) :]
        spread = float(np.ptp(after) / after.mean())
        slack = min(slack, 0.05 - spread)
        parts.append(
            f"{load:g} kg: {after.min():.2f}-{after.max():.2f} J (spread {100 * spread:.1f} %)"
        )
    papers = "; ".join(
        f"{ld:g} kg: {min(p[ld][t]['pd'][1] for t in (20.0, 40.0, 70.0)):.2f}-"
        f"{max(p[ld][t]['pd'][1] for t in (20.0, 40.0, 70.0)):.2f} J"
        for ld in (0.0, 0.5)
    )
    out = [
        _claim(
            "pd-energy-constant",
            "PD's energy stays constant after the start-up transient (no adaptation)",
            f"{papers} from 20 s (sec. 3.3, Table 1)",
            "; ".join(parts),
            slack,
            0.02,
            "at both loads, PD's energy per cycle from 20 s on spreads by less than 5 % of its "
            "mean; marginal above 3 %",
        )
    ]
    parts, papers, slack = [], [], math.inf
    for load in (0.0, 0.5):
        m = metrics[("tacit", load)]
        e0, e1 = float(m.energy[m.at(AFTER_TRANSIENT)]), float(m.energy[-1])
        d = _rel(e1, e0)
        slack = min(slack, 0.02 - d)
        parts.append(f"{load:g} kg: {e0:.2f} -> {e1:.2f} J ({_pct(d)})")
        q0, q1 = p[load][AFTER_TRANSIENT]["tacit"][1][0], p[load][PAPER_DURATION]["tacit"][1][0]
        papers.append(f"{load:g} kg: {q0:.2f} -> {q1:.2f} J ({_pct(_rel(q1, q0))})")
    out.append(
        _claim(
            "tacit-energy-minimized",
            "tacit learning's energy is minimised during learning",
            "; ".join(papers) + " (10 s -> 70 s, sec. 3.3, Table 1)",
            "; ".join(parts) + " (10 s -> 70 s)",
            slack,
            0.04,
            "at both loads, tacit's last-cycle energy is at most 2 % above that of the cycle "
            "ending at 10 s (after the start-up transient); marginal unless it has fallen by at "
            "least 2 %",
        )
    )
    return out


def _optimum(metrics, table2: Table2Like) -> Claim:
    parts, papers, slack = [], [], math.inf
    for row in table2.rows:
        load = float(row["load_kg"])
        tacit = (
            float(metrics[("tacit", load)].energy[-1])
            if ("tacit", load) in metrics
            else (float(row["tacit_energy_j"]))
        )
        opt = float(row["energy_j"])
        d = _rel(tacit, opt)
        slack = min(slack, 0.10 - abs(d))
        parts.append(f"{load:g} kg: tacit {tacit:.2f} J, optimum {opt:.2f} J ({_pct(d)})")
        pt, po = paper.TABLE1[load][PAPER_DURATION]["tacit"][1][0], paper.TABLE2[load][1]
        papers.append(f"{load:g} kg: tacit {pt:.2f} J, optimum {po:.2f} J ({_pct(_rel(pt, po))})")
    return _claim(
        "optimum-energy",
        _OPTIMUM_TEXT,
        "; ".join(papers) + " (sec. 3.4, Table 2)",
        "; ".join(parts),
        slack,
        0.02,
        "at both loads, tacit's last-cycle energy within 10 % of the model-based optimum's "
        "(replayed, feedback included, as in Table 2); marginal beyond 8 %",
    )


def _shift_everywhere(metrics, directions) -> Claim:
    runs = [(f"{ld:g} kg", metrics[("tacit", ld)]) for ld in (0.0, 0.5)]
    runs += [(f"direction {i + 1}", m) for i, (_, m) in enumerate(directions)]
    parts, slack = [], math.inf
    for name, m in runs:
        ff, fb = float(m.share_ff[-1]), float(m.share_fb[-1])
        s = min(ff - m.share_ff[0], ff - fb, 0.5 * m.share_fb[0] - fb)
        slack = min(slack, float(s))
        parts.append(
            f"{name}: FF {100 * ff:.0f} %, FB {100 * fb:.0f} % (from {100 * m.share_fb[0]:.0f} %)"
        )
    return _claim(
        "ff-fb-shift-everywhere",
        "the FF share grows and the FB share shrinks for all directions and loads",
        "for all the directions and different loads (discussion)",
        "; ".join(parts),
        slack,
        0.05,
        "in every tacit run (both loads, three directions), at 70 s the FF share is above its "
        "first cycle's and above the FB share, and the FB share is below half its first "
        "cycle's; marginal when one holds by less than 5 points",
    )


def _last_cycle(res: SimulationResult) -> slice:
    per = round(res.task.period / res.dt)
    k = res.t.shape[0] // per
    return slice((k - 1) * per, k * per)


def _phase_form(results) -> Claim:
    dist, centred = {}, {}
    for ctrl in ("pd", "tacit"):
        a, b = (
            np.degrees(results[(ctrl, ld)].q[_last_cycle(results[(ctrl, ld)]), :2])
            for ld in (0.0, 0.5)
        )
        n = min(len(a), len(b))
        a, b = a[:n], b[:n]
        dist[ctrl] = float(np.sqrt(((a - b) ** 2).sum(axis=1).mean()))
        c = (a - a.mean(axis=0)) - (b - b.mean(axis=0))
        centred[ctrl] = float(np.sqrt((c**2).sum(axis=1).mean()))
    return _claim(
        "phase-form-similar-across-loads",
        "the shoulder-elbow phase form is similar across loads for tacit learning, not for PD",
        "PD's phase form changes with 0.5 kg, tacit's is similar (sec. 3.2, Fig. 5)",
        f"RMS distance between the 0 and 0.5 kg last-cycle paths: tacit {dist['tacit']:.1f} "
        f"deg, PD {dist['pd']:.1f} deg (shape alone, means removed: tacit "
        f"{centred['tacit']:.1f}, PD {centred['pd']:.1f} deg)",
        1.0 - dist["tacit"] / dist["pd"],
        0.2,
        "the RMS distance, paired in time, between the last cycle's (shoulder, elbow) paths at "
        "0 and 0.5 kg is smaller for tacit than for PD; marginal when by less than 20 %",
    )


def _neutral(results) -> Claim:
    parts, slack = [], math.inf
    for load in (0.0, 0.5):
        d = {}
        for ctrl in ("pd", "tacit"):
            res = results[(ctrl, load)]
            gains = res.controller.get("gains", {}) if isinstance(res.controller, dict) else {}
            neutral = np.asarray(gains.get("neutral", START_POSTURE), dtype=float)
            q = res.q[_last_cycle(res)]
            d[ctrl] = float(np.degrees(np.sqrt(((q - neutral) ** 2).sum(axis=1)).mean()))
        slack = min(slack, 0.5 - d["tacit"] / d["pd"])
        parts.append(f"{load:g} kg: tacit {d['tacit']:.1f} deg, PD {d['pd']:.1f} deg")
    return _claim(
        "toward-neutral-posture",
        "tacit learning seeks the joint space around the neutral posture (0, 90, 0) deg",
        "tacit's phase portraits shift toward the neutral posture (sec. 3.1, Fig. 4)",
        "mean distance of the last cycle's joint angles from neutral: " + "; ".join(parts),
        slack,
        0.1,
        "at both loads, tacit's last-cycle mean distance from the neutral posture is below "
        "half PD's; marginal above 40 %",
    )


def _ff_pattern(results) -> Claim:
    parts, worst = [], 0.0
    for load in (0.0, 0.5):
        res = results[("tacit", load)]
        last = _last_cycle(res)
        per = last.stop - last.start
        a = res.tau_ff[last]
        b = res.tau_ff[last.start - per : last.start]
        r = float(np.sqrt(((a - b) ** 2).mean()) / np.sqrt((a**2).mean()))
        worst = max(worst, r)
        parts.append(f"{load:g} kg: {100 * r:.2f} %")
    return _claim(
        "ff-pattern-converges",
        "the integrated (FF) torque converges to a fixed within-cycle pattern",
        "converging into a certain form (sec. 3.2, Fig. 6)",
        "RMS change of the FF torque from the second-last to the last cycle, over its RMS: "
        + "; ".join(parts),
        100 * (0.01 - worst),
        0.5,
        "at both loads, the FF torques of the last two cycles differ by less than 1 % RMS of "
        "their value; marginal above 0.5 %",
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


def check_claims(
    runs: PaperRunsLike,
    table2: Table2Like | None = None,
    *,
    contrasts: ContrastsLike | None = None,
    cerebellar: CerebellarLike | None = None,
) -> list[Claim]:
    """Check every claim our runs can check, in the order of :data:`CLAIM_IDS`.

    Parameters
    ----------
    runs : PaperRuns
        The runs of :func:`tacitarm.experiments.figures.run_paper`: 70 s runs of
        ``"pd"``, ``"tacit"`` and ``"high_gain_pd"`` at 0 and 0.5 kg, and tacit
        learning on the three tilted lines, in order.
    table2 : Table2, optional
        The result of :func:`tacitarm.experiments.table2.table2`. Without it the
        claim ``"optimum-energy"`` is left out (see :func:`unchecked_claims`).
    contrasts : Contrasts, optional
        The result of :func:`tacitarm.experiments.contrasts.contrasts`, with
        ``"tacit"`` and ``"fel_ik"`` at each of its loads. Without it the claims of
        :data:`CONTRAST_CLAIM_IDS` are left out; without ``"fel_optimal"`` rows
        (no casadi) ``"tacit-energy-near-fel-optimal"`` is.
    cerebellar : CerebellarResult, optional
        The result of :func:`tacitarm.experiments.cerebellar.cerebellar`, with the
        learning levels 1 and 0 among its levels. Without it the claims of
        :data:`CEREBELLAR_CLAIM_IDS` are left out.

    Returns
    -------
    list of Claim

    Raises
    ------
    ParameterError
        When ``contrasts`` lacks a ``"tacit"`` or ``"fel_ik"`` run at one of its
        loads, or ``cerebellar`` lacks level 1 or 0.
    """
    metrics, directions, results = runs.metrics, list(runs.directions), runs.results
    out = _shares(metrics)
    out += [_correlation(metrics), _joint_energy(metrics), _convergence(metrics)]
    out += _high_gain(metrics)
    out += _directions(directions)[:1]
    out += _energy_vs_pd(metrics)[:1]
    out += _errors(metrics)
    out += _energy_trends(metrics)
    out += _energy_vs_pd(metrics)[1:]
    if table2 is not None:
        out.append(_optimum(metrics, table2))
    out += _directions(directions)[1:]
    out.append(_shift_everywhere(metrics, directions))
    out += [_phase_form(results), _neutral(results), _ff_pattern(results)]
    if cerebellar is not None:
        out += _cerebellar_claims(cerebellar)
    if contrasts is not None:
        out += [_adaptability(contrasts), _fel_energy(contrasts)]
        optimal = _fel_optimal(contrasts)
        if optimal is not None:
            out.append(optimal)
    order = {cid: i for i, cid in enumerate(CLAIM_IDS)}
    return sorted(out, key=lambda c: order[c.id])


def unchecked_claims(
    table2: Table2Like | None = None,
    reason: str | None = None,
    *,
    contrasts: ContrastsLike | None = None,
    cerebellar: CerebellarLike | None = None,
    contrasts_reason: str | None = None,
    cerebellar_reason: str | None = None,
) -> list[Unchecked]:
    """The claims :func:`check_claims` leaves out with these arguments, and why.

    Parameters
    ----------
    table2, contrasts, cerebellar
        As given to :func:`check_claims`.
    reason, contrasts_reason, cerebellar_reason : str, optional
        Why Table 2, the contrasts or the cerebellar scale were not computed (a
        default reason otherwise).

    Returns
    -------
    list of Unchecked
        In the order of :data:`CLAIM_IDS`.
    """
    out = []
    if table2 is None:
        why = reason or "needs Table 2 (model-based optimal control), which needs casadi"
        out.append(Unchecked("optimum-energy", _OPTIMUM_TEXT, why))
    if cerebellar is None:
        why = cerebellar_reason or (
            "needs the cerebellar patient scale (tacitarm.experiments.cerebellar.cerebellar "
            "with levels 1 and 0)"
        )
        out += [Unchecked(cid, _TEXTS[cid], why) for cid in CEREBELLAR_CLAIM_IDS]
    if contrasts is None:
        why = contrasts_reason or (
            "needs the contrast with FEL (tacitarm.experiments.contrasts.contrasts)"
        )
        out += [Unchecked(cid, _TEXTS[cid], why) for cid in CONTRAST_CLAIM_IDS]
    elif _fel_optimal(contrasts) is None:
        notes = [n for n in getattr(contrasts, "notes", ()) if "FEL (b)" in n]
        why = "; ".join(notes) or "needs FEL (b) (controller 'fel_optimal'), which was not run"
        out.append(
            Unchecked(
                "tacit-energy-near-fel-optimal", _TEXTS["tacit-energy-near-fel-optimal"], why
            )
        )
    order = {cid: i for i, cid in enumerate(CLAIM_IDS)}
    return sorted(out, key=lambda u: order[u.id])


def summary(claims: Iterable[Claim], *, name_failing: bool = True) -> str:
    """One line: "N of M claims reproduced, K marginal, J not reproduced".

    With ``name_failing`` the claims not reproduced follow, after a colon.
    """
    claims = list(claims)
    n = {v: [c for c in claims if c.verdict == v] for v in VERDICTS}
    line = (
        f"{len(n['reproduced'])} of {len(claims)} claims reproduced, {len(n['marginal'])} "
        f"marginal, {len(n['not reproduced'])} not reproduced"
    )
    if name_failing and n["not reproduced"]:
        line += ": " + "; ".join(c.text for c in n["not reproduced"])
    return line


def claims_to_json(claims: Iterable[Claim]) -> str:
    """``claims.json``: a list of objects with id, claim, paper, ours, verdict and rule."""
    return json.dumps([c.to_dict() for c in claims], indent=1, ensure_ascii=False) + "\n"
