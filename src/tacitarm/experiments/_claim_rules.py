"""What a claim is and how its verdict is reached (shared by the claims of the paper)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from tacitarm.metrics.cycles import CycleMetrics
from tacitarm.result import SimulationResult

#: The three verdicts, from best to worst.
VERDICTS = ("reproduced", "marginal", "not reproduced")

#: Time at which the start-up transient of the PD part is over [s] (the paper, sec. 3.3).
AFTER_TRANSIENT = 10.0


class PaperRunsLike(Protocol):
    """What :func:`check_claims` reads: the runs of :func:`.paper_runs.run_paper`."""

    results: dict[tuple[str, float], SimulationResult]
    metrics: dict[tuple[str, float], CycleMetrics]
    directions: Sequence[tuple[SimulationResult, CycleMetrics]]


class EnginesLike(Protocol):
    """What :func:`check_claims` reads of the engines experiment (see :mod:`.engines`)."""

    rows: list[dict[str, Any]]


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
    "paper-engine-energies",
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
#: The claims checked from the engines experiment (Table 1 on the paper's engine, ODE).
ENGINE_CLAIM_IDS = ("paper-engine-energies",)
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

_ENGINE_TEXT = (
    "the paper's engine (ODE) with the paper's parameters gives the paper's energies "
    "(Table 1, 70 s)"
)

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
