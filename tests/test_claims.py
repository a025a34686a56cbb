"""Every claim's verdict, computed from the paper's 70 s runs (a change that flips one fails)."""

import json

import pytest

from tacitarm.experiments.claims import (
    CLAIM_IDS,
    VERDICTS,
    Claim,
    check_claims,
    claims_to_json,
    summary,
    unchecked_claims,
)
from tacitarm.experiments.figures import run_paper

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


@pytest.fixture(scope="module")
def runs():
    return run_paper()


@pytest.fixture(scope="module")
def claims(runs):
    return check_claims(runs)


def test_every_verdict(claims):
    got = {c.id: c.verdict for c in claims}
    assert got == EXPECTED


def test_claims_are_complete_and_ordered(claims):
    # without Table 2 every claim but the optimum's is checked, in the order of CLAIM_IDS
    assert [c.id for c in claims] == [i for i in CLAIM_IDS if i != "optimum-energy"]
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
    (u,) = unchecked_claims(None)
    assert u.id == "optimum-energy" and "casadi" in u.reason
    assert unchecked_claims(object()) == []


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
    assert [c.id for c in claims] == list(CLAIM_IDS)
    # tacit 14.09 J / 25.73 J against the optimum's 12.16 J / 19.84 J: 16 % and 30 % above
    assert by["optimum-energy"].verdict == "not reproduced"
    assert "+15.8 %" in by["optimum-energy"].ours and "+29.7 %" in by["optimum-energy"].ours
    assert {c.id: c.verdict for c in claims if c.id != "optimum-energy"} == EXPECTED
