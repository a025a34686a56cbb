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

from tacitarm.experiments._claim_rules import (
    _ENGINE_TEXT,
    _OPTIMUM_TEXT,
    _TEXTS,
    CEREBELLAR_CLAIM_IDS,
    CLAIM_IDS,
    CONTRAST_CLAIM_IDS,
    ENGINE_CLAIM_IDS,
    VERDICTS,
    CerebellarLike,
    Claim,
    ContrastsLike,
    EnginesLike,
    PaperRunsLike,
    Table2Like,
    Unchecked,
)
from tacitarm.experiments._discussion_claims import (
    _adaptability,
    _cerebellar_claims,
    _fel_energy,
    _fel_optimal,
    interaction_cancelled,
)
from tacitarm.experiments._paper_claims import (
    _convergence,
    _correlation,
    _directions,
    _energy_trends,
    _energy_vs_pd,
    _errors,
    _ff_pattern,
    _high_gain,
    _joint_energy,
    _neutral,
    _optimum,
    _paper_engine,
    _phase_form,
    _shares,
    _shift_everywhere,
    paper_engine_rows,
)

__all__ = [
    "CEREBELLAR_CLAIM_IDS",
    "CLAIM_IDS",
    "CONTRAST_CLAIM_IDS",
    "ENGINE_CLAIM_IDS",
    "VERDICTS",
    "Claim",
    "Unchecked",
    "check_claims",
    "interaction_cancelled",
    "unchecked_claims",
]


def check_claims(
    runs: PaperRunsLike,
    table2: Table2Like | None = None,
    *,
    contrasts: ContrastsLike | None = None,
    cerebellar: CerebellarLike | None = None,
    engines: EnginesLike | None = None,
) -> list[Claim]:
    """Check every claim our runs can check, in the order of :data:`CLAIM_IDS`.

    Parameters
    ----------
    runs : PaperRuns
        The runs of :func:`tacitarm.experiments.paper_runs.run_paper`: 70 s runs of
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
    engines : EnginesResult, optional
        The result of :func:`tacitarm.experiments.engines.engines` (Table 1 on
        ODE at the paper's settings among its settings). Without it, or where
        ODE was skipped, the claim ``"paper-engine-energies"`` is left out.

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
    engine_claim = None if engines is None else _paper_engine(engines)
    if engine_claim is not None:
        out.append(engine_claim)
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
    engines: EnginesLike | None = None,
    engines_reason: str | None = None,
) -> list[Unchecked]:
    """The claims :func:`check_claims` leaves out with these arguments, and why.

    Parameters
    ----------
    table2, contrasts, cerebellar, engines
        As given to :func:`check_claims`.
    reason, contrasts_reason, cerebellar_reason, engines_reason : str, optional
        Why Table 2, the contrasts, the cerebellar scale or the engines
        experiment were not computed (a default reason otherwise).

    Returns
    -------
    list of Unchecked
        In the order of :data:`CLAIM_IDS`.
    """
    out = []
    if table2 is None:
        why = reason or "needs Table 2 (model-based optimal control), which needs casadi"
        out.append(Unchecked("optimum-energy", _OPTIMUM_TEXT, why))
    if engines is None or _paper_engine(engines) is None:
        skipped = [] if engines is None else paper_engine_rows(engines)
        why = engines_reason or (
            f"ODE was not run: {skipped[0]['reason']}"
            if skipped
            else "needs Table 1 on the paper's engine, ODE, at the paper's settings "
            "(tacitarm.experiments.engines.engines; tacitarm reproduce engines)"
        )
        out += [Unchecked(cid, _ENGINE_TEXT, why) for cid in ENGINE_CLAIM_IDS]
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
