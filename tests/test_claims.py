"""Every claim's verdict, computed from the paper's 70 s runs (a change that flips one fails)."""

import json

import pytest

from tacitarm.experiments.cerebellar import cerebellar
from tacitarm.experiments.claims import (
    CEREBELLAR_CLAIM_IDS,
    CLAIM_IDS,
    CONTRAST_CLAIM_IDS,
    ENGINE_CLAIM_IDS,
    VERDICTS,
    Claim,
    check_claims,
    interaction_cancelled,
    unchecked_claims,
)
from tacitarm.experiments.contrasts import contrasts
from tacitarm.experiments.paper_runs import run_paper
from tacitarm.reporting import claims_summary as summary
from tacitarm.reporting import claims_to_json

#: The verdicts of today's runs (native engine, semi-implicit Euler, dt 1 ms, De Leva).
EXPECTED = {
    "fb-share-0kg": "reproduced",
    "ff-share-0kg": "reproduced",
    "fb-share-0.5kg": "reproduced",
    "ff-share-0.5kg": "reproduced",
    "synergy-correlation": "reproduced",
    "joint-energy-shift": "reproduced",
    "convergence": "reproduced",
    "high-gain-similar-error": "reproduced",
    # 25.84 J against 25.73 J at 0.5 kg: holds by 0.4 %, under the 5 % margin
    "high-gain-more-energy": "marginal",
    "direction2-most-energy": "reproduced",
    # 25.7 J against PD's 19.5 J
    "tacit-less-energy-than-pd-0.5kg": "not reproduced",
    "tacit-error-below-pd": "reproduced",
    # PD's error after 10 s spreads by 1.1 % at 0.5 kg, under 2 % by less than a point
    "tacit-error-falls-pd-flat": "marginal",
    # PD at 0.5 kg still rings by 3.3 % after 20 s
    "pd-energy-constant": "marginal",
    # 0 kg: 14.03 -> 14.09 J, flat rather than falling
    "tacit-energy-minimized": "marginal",
    # 0.5 kg: tacit 32 % above PD
    "energy-similar-fb-tacit": "not reproduced",
    # error 0.060 -> 0.261 m
    "direction2-converges": "not reproduced",
    # direction 2 ends with FB 79 %, FF 51 %
    "ff-fb-shift-everywhere": "not reproduced",
    "phase-form-similar-across-loads": "reproduced",
    "toward-neutral-posture": "reproduced",
    "ff-pattern-converges": "reproduced",
}


#: The verdicts of the paper's discussion, from the contrasts (without FEL (b)) and the
#: cerebellar scale (levels 1, 0.5, 0.2, 0 at 0.5 kg), both 70 s.
EXPECTED_DISCUSSION = {
    # mean FF 1.129 / 1.229 N m against gravity's 1.120 / 1.218 N m
    "ff-compensates-gravity": "reproduced",
    # the FF cancels -0.1 % / -6.1 % of the interaction torque's variance (r -0.02 / -0.34)
    "ff-compensates-interaction": "not reproduced",
    # the feedback-only path deviates 11.1 % of the line, tacit's 17.4 %
    "patient-curved-path": "not reproduced",
    # r +0.82 (C = 0.15 1/s) against -0.19 (C = 0)
    "patient-lacks-coordination": "reproduced",
    # tacit's error 55-123 times FEL (a)'s
    "adaptability-similar-to-fel": "not reproduced",
    # FEL (a) 13.60 / 22.32 J against tacit's 14.09 / 25.73 J
    "fel-no-energy-optimisation": "not reproduced",
}


@pytest.fixture(scope="module")
def runs():
    return run_paper()


@pytest.fixture(scope="module")
def contrast():
    return contrasts(loads=(0.0, 0.5), duration=70.0, controllers=("pd", "tacit", "fel_ik"))


@pytest.fixture(scope="module")
def scale():
    return cerebellar(levels=(1.0, 0.5, 0.2, 0.0), duration=70.0, load=0.5)


@pytest.fixture(scope="module")
def discussion(runs, contrast, scale):
    return check_claims(runs, contrasts=contrast, cerebellar=scale)


@pytest.fixture(scope="module")
def claims(runs):
    return check_claims(runs)


def test_every_verdict(claims):
    got = {c.id: c.verdict for c in claims}
    assert got == EXPECTED


def test_claims_are_complete_and_ordered(claims):
    # without Table 2, the contrasts, the cerebellar scale and the engines, every other claim
    # is checked, in the order of CLAIM_IDS
    left_out = {"optimum-energy", *CONTRAST_CLAIM_IDS, *CEREBELLAR_CLAIM_IDS, *ENGINE_CLAIM_IDS}
    assert [c.id for c in claims] == [i for i in CLAIM_IDS if i not in left_out]
    for c in claims:
        assert c.verdict in VERDICTS
        assert c.text and c.paper and c.ours and c.rule and c.margin > 0
        # the verdict follows from the slack and the margin
        if c.slack < 0:
            assert c.verdict == "not reproduced"
        elif c.slack < c.margin:
            assert c.verdict == "marginal"
        else:
            assert c.verdict == "reproduced"


def test_numbers_behind_the_headline_failures(claims):
    by = {c.id: c for c in claims}
    assert "25.73 J" in by["tacit-less-energy-than-pd-0.5kg"].ours
    assert "19.51 J" in by["tacit-less-energy-than-pd-0.5kg"].ours
    assert "0.261 m" in by["direction2-converges"].ours
    assert "+0.4 %" in by["high-gain-more-energy"].ours


def test_summary_names_the_failures(claims):
    line = summary(claims)
    assert line.startswith("13 of 21 claims reproduced, 4 marginal, 4 not reproduced: ")
    for c in claims:
        assert (c.text in line) == (c.verdict == "not reproduced")
    assert summary(claims, name_failing=False) == (
        "13 of 21 claims reproduced, 4 marginal, 4 not reproduced"
    )


def test_claims_json_keys(claims):
    data = json.loads(claims_to_json(claims))
    assert len(data) == len(claims)
    for obj, c in zip(data, claims, strict=True):
        assert set(obj) == {"id", "claim", "paper", "ours", "verdict", "rule"}
        assert obj["id"] == c.id and obj["verdict"] in VERDICTS


def test_without_table2_the_optimum_claim_is_listed_as_not_checked():
    u = unchecked_claims(None)[0]
    assert u.id == "optimum-energy" and "casadi" in u.reason
    assert "optimum-energy" not in {x.id for x in unchecked_claims(object())}


def test_without_the_experiments_their_claims_are_listed_as_not_checked():
    ids = [u.id for u in unchecked_claims(None)]
    assert ids == [i for i in CLAIM_IDS if i in {"optimum-energy"} | set(CONTRAST_CLAIM_IDS)
                   | set(CEREBELLAR_CLAIM_IDS) | set(ENGINE_CLAIM_IDS)]  # fmt: skip
    by = {u.id: u for u in unchecked_claims(None)}
    assert "tacitarm reproduce engines" in by["paper-engine-energies"].reason
    for cid in CONTRAST_CLAIM_IDS:
        assert "contrasts" in by[cid].reason and by[cid].text
    for cid in CEREBELLAR_CLAIM_IDS:
        assert "cerebellar" in by[cid].reason and by[cid].text
    why = unchecked_claims(
        None, contrasts_reason="skipped by --fast", cerebellar_reason="skipped too"
    )
    assert {u.reason for u in why if u.id in CONTRAST_CLAIM_IDS} == {"skipped by --fast"}
    assert {u.reason for u in why if u.id in CEREBELLAR_CLAIM_IDS} == {"skipped too"}


def test_discussion_verdicts(discussion):
    got = {c.id: c.verdict for c in discussion}
    assert {k: got[k] for k in EXPECTED_DISCUSSION} == EXPECTED_DISCUSSION
    # the claims of the paper's runs keep their verdicts
    assert {k: v for k, v in got.items() if k not in EXPECTED_DISCUSSION} == EXPECTED
    # FEL (b) did not run: its claim is left out (and the engines' and Table 2's), in
    # CLAIM_IDS order otherwise
    left_out = ("optimum-energy", "tacit-energy-near-fel-optimal", *ENGINE_CLAIM_IDS)
    assert [c.id for c in discussion] == [i for i in CLAIM_IDS if i not in left_out]
    for c in discussion:
        assert c.text and c.paper and c.ours and c.rule and c.margin > 0
        assert c.verdict == ("not reproduced" if c.slack < 0 else
                             "marginal" if c.slack < c.margin else "reproduced")  # fmt: skip


def test_discussion_numbers(discussion, scale):
    by = {c.id: c for c in discussion}
    fel = by["fel-no-energy-optimisation"].ours
    assert "tacit 14.09 J, FEL (a) 13.60 J" in fel and "tacit 25.73 J, FEL (a) 22.32 J" in fel
    inter = by["ff-compensates-interaction"].ours
    assert "-0.02 / -0.34" in inter and "-0.1 % / -6.1 %" in inter
    cancelled = interaction_cancelled(scale, 1.0)
    assert abs(cancelled["shoulder"]) < 0.05 and abs(cancelled["elbow"]) < 0.1
    assert "C = 0 11.1 %" in by["patient-curved-path"].ours
    assert "17.4 %" in by["patient-curved-path"].ours
    coord = by["patient-lacks-coordination"].ours
    assert "1: +0.82" in coord and "0: -0.19" in coord and "161 mm" in coord
    assert "1.129 / 1.229" in by["ff-compensates-gravity"].ours
    assert "x55" in by["adaptability-similar-to-fel"].ours
    for cid in EXPECTED_DISCUSSION:
        assert ("sec. " in by[cid].paper) and by[cid].rule


def test_discussion_summary_and_json(discussion):
    assert summary(discussion, name_failing=False) == (
        "15 of 27 claims reproduced, 4 marginal, 8 not reproduced"
    )
    data = json.loads(claims_to_json(discussion))
    assert len(data) == 27
    assert all(set(o) == {"id", "claim", "paper", "ours", "verdict", "rule"} for o in data)


def test_discussion_not_checked(contrast, scale):
    (opt, eng, fel_b) = unchecked_claims(None, contrasts=contrast, cerebellar=scale)
    assert opt.id == "optimum-energy" and eng.id == "paper-engine-energies"
    assert fel_b.id == "tacit-energy-near-fel-optimal" and "fel_optimal" in fel_b.reason
    assert unchecked_claims(object(), contrasts=contrast, cerebellar=scale) == [eng, fel_b]


def test_discussion_inputs_are_checked(runs, contrast, scale):
    import dataclasses

    from tacitarm import ParameterError

    no_patient = dataclasses.replace(scale, levels=scale.levels[:3], rows=scale.rows[:3])
    with pytest.raises(ParameterError, match=r"levels 1 .* and 0 .*got levels \[1.0, 0.5, 0.2\]"):
        check_claims(runs, cerebellar=no_patient)
    no_fel = dataclasses.replace(
        contrast, rows=[r for r in contrast.rows if r["controller"] != "fel_ik"]
    )
    with pytest.raises(ParameterError, match="'fel_ik' run at each of its loads"):
        check_claims(runs, contrasts=no_fel)


def test_discussion_verdicts_flip_with_the_numbers(runs, contrast, scale):
    """The new verdicts are computed: a curved patient path and a cheaper tacit pass."""
    import dataclasses

    rows = [dict(r) for r in scale.rows]
    rows[scale.index(0.0)]["path_deviation"] = 0.30
    curved = dataclasses.replace(scale, rows=tuple(rows))
    cheap = dataclasses.replace(
        contrast,
        rows=[{**r, "energy_j": 10.0} if r["controller"] == "tacit" else r for r in contrast.rows],
    )
    by = {c.id: c for c in check_claims(runs, contrasts=cheap, cerebellar=curved)}
    assert by["patient-curved-path"].verdict == "reproduced"
    assert by["fel-no-energy-optimisation"].verdict == "reproduced"


def test_verdicts_flip_with_the_numbers(runs):
    """The verdicts are computed: a tacit run with less energy than PD passes the claim."""
    import dataclasses

    import numpy as np

    metrics = dict(runs.metrics)
    m = metrics[("tacit", 0.5)]
    metrics[("tacit", 0.5)] = dataclasses.replace(m, energy=np.full_like(m.energy, 15.0))
    fake = dataclasses.replace(runs, metrics=metrics)
    by = {c.id: c for c in check_claims(fake)}
    assert by["tacit-less-energy-than-pd-0.5kg"].verdict == "reproduced"
    assert by["high-gain-more-energy"].verdict == "reproduced"


def test_claim_is_frozen():
    import dataclasses

    c = Claim("x", "t", "p", "o", "reproduced", "r", 1.0, 2.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.verdict = "marginal"


@pytest.mark.slow
def test_optimum_claim_with_table2(runs):
    pytest.importorskip("casadi")
    from tacitarm.experiments.table2 import table2

    tab2 = table2()
    claims = check_claims(runs, tab2)
    by = {c.id: c for c in claims}
    left_out = {*CONTRAST_CLAIM_IDS, *CEREBELLAR_CLAIM_IDS, *ENGINE_CLAIM_IDS}
    assert [c.id for c in claims] == [i for i in CLAIM_IDS if i not in left_out]
    # tacit 14.09 J / 25.73 J against the optimum's 12.16 J / 19.84 J: 16 % and 30 % above
    assert by["optimum-energy"].verdict == "not reproduced"
    assert "+15.8 %" in by["optimum-energy"].ours and "+29.7 %" in by["optimum-energy"].ours
    assert {c.id: c.verdict for c in claims if c.id != "optimum-energy"} == EXPECTED


@pytest.mark.slow
def test_fel_optimal_claim_with_casadi(runs):
    """FEL (b), the minimum-energy optimum tracked by FEL (~20 s of solves and runs)."""
    pytest.importorskip("casadi")
    con = contrasts(
        loads=(0.0, 0.5), duration=70.0, controllers=("tacit", "fel_ik", "fel_optimal")
    )
    by = {c.id: c for c in check_claims(runs, contrasts=con)}
    c = by["tacit-energy-near-fel-optimal"]
    # tacit 14.09 / 25.73 J against FEL (b)'s 12.21 / 19.88 J
    assert c.verdict == "not reproduced"
    assert "+15.4 %" in c.ours and "+29.4 %" in c.ours
    assert "tacit-energy-near-fel-optimal" not in {
        u.id for u in unchecked_claims(None, contrasts=con)
    }


@pytest.fixture(scope="module")
def paper_engine():
    """Table 1's six 70 s runs on ODE at the paper's settings (skipped without ODE)."""
    from tacitarm.experiments import engines as ex

    return ex.engines([s for s in ex.FULL_GRID if s.label == ex.PAPER_SETTING], threads=2)


def test_paper_engine_claim(runs, paper_engine):
    """ODE (dWorldStep, ERP 0.2, CFM 1e-10, given inertias, 1 ms) against Table 1's energies.

    Measured: PD 12.73 / 19.51 J, tacit 14.08 / 25.72 J, high-gain PD 16.28 / 25.83 J (0 /
    0.5 kg) against the paper's 15.06 / 26.32, 15.05 / 23.20, 17.92 / 31.20 J: PD at 0.5 kg
    is 25.9 % below, far outside the 10 % band.
    """
    rows = paper_engine.rows
    if rows[0]["status"] == "skipped":
        (u,) = [
            x for x in unchecked_claims(None, engines=paper_engine) if x.id in ENGINE_CLAIM_IDS
        ]
        assert u.reason.startswith("ODE was not run: engine 'ode' needs")
        pytest.skip(rows[0]["reason"])
    claims = check_claims(runs, engines=paper_engine)
    by = {c.id: c for c in claims}
    c = by["paper-engine-energies"]
    assert c.verdict == "not reproduced"
    assert c.slack == pytest.approx(0.10 - 0.259, abs=0.003)
    assert "pd 0.5 kg 19.51 J (-25.9 %)" in c.ours and "pd 0.5 kg 26.32 J" in c.paper
    assert "ERP 0.2, CFM 1e-10" in c.ours and "10 %" in c.rule
    # the other verdicts are those of the paper's runs
    assert {k: x.verdict for k, x in by.items() if k != c.id} == EXPECTED
    assert "paper-engine-energies" not in {
        u.id for u in unchecked_claims(None, engines=paper_engine)
    }
    assert summary(claims, name_failing=False) == (
        "13 of 22 claims reproduced, 4 marginal, 5 not reproduced"
    )


def test_paper_engine_verdict_flips_with_the_numbers(runs, paper_engine):
    """Computed: the paper's energies would pass, 9 % off is marginal, a diverged run fails."""
    import dataclasses

    if paper_engine.rows[0]["status"] == "skipped":
        pytest.skip(paper_engine.rows[0]["reason"])

    def verdict(scale=None, status=None):
        rows = []
        for r in paper_engine.rows:
            r = dict(r)
            if scale is not None:
                r["energy_j"] = r["paper_energy_j"] * scale
            if status is not None and r["controller"] == "tacit":
                r["status"], r["reason"], r["energy_j"] = status, "test", None
            rows.append(r)
        eng = dataclasses.replace(paper_engine, rows=rows)
        return {c.id: c for c in check_claims(runs, engines=eng)}["paper-engine-energies"].verdict

    assert verdict(1.0) == "reproduced"
    assert verdict(1.09) == "marginal" and verdict(0.91) == "marginal"
    assert verdict(1.11) == "not reproduced"
    assert verdict(1.0, "diverged") == "not reproduced"
    # a setting that ran at other ODE parameters is not the paper's: the claim is not checked
    other = dataclasses.replace(paper_engine, rows=[{**r, "erp": 0.5} for r in paper_engine.rows])
    assert "paper-engine-energies" not in {c.id for c in check_claims(runs, engines=other)}
