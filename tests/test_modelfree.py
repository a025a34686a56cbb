"""Model-free baselines with a cost: CMA-ES on gains and on a periodic torque profile."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tacitarm import ParameterError
from tacitarm.optimal.modelfree import (
    ModelFreeSettings,
    optimise_gains,
    optimise_torque_profile,
)
from tacitarm.reporting import to_json, to_text

cma = pytest.importorskip("cma")

SMALL = {"budget": 8, "seed": 3, "popsize": 4, "last_cycles": 2}


def test_gains_repeatable_with_a_seed():
    a = optimise_gains(0.0, SMALL, duration_s=6.0)
    b = optimise_gains(0.0, SMALL, duration_s=6.0)
    assert a.evaluations == b.evaluations == 8
    assert a.cost == b.cost and a.energy_j == b.energy_j
    assert a.best == b.best
    assert np.array_equal(a.history, b.history)
    assert a.cost <= a.start_cost
    assert set(a.best) >= {"k", "A", "B", "C"}
    json.dumps(a.to_dict())


def test_torque_profile_improves_on_its_start_and_repeats():
    settings = {"budget": 60, "seed": 2, "popsize": 6, "last_cycles": 2, "sigma0": 0.05}
    a = optimise_torque_profile(0.0, settings, n_intervals=5, cycles=3)
    b = optimise_torque_profile(0.0, settings, n_intervals=5, cycles=3)
    assert a.evaluations == 60 and a.generations == 10
    assert a.cost < 0.9 * a.start_cost
    assert np.array_equal(a.best["torques"], b.best["torques"])
    assert a.best["torques"].shape == (5, 3)
    assert a.cost == b.cost
    assert np.all(np.diff(a.history) <= 0)


def test_other_seed_other_search():
    a = optimise_gains(0.0, SMALL, duration_s=6.0)
    b = optimise_gains(0.0, {**SMALL, "seed": 4}, duration_s=6.0)
    assert a.best != b.best


@pytest.mark.parametrize(
    ("settings", "field"),
    [
        ({"budget": 0}, "budget"),
        ({"budget": 4, "popsize": 8}, "popsize"),
        ({"seed": -1}, "seed"),
        ({"error_weight": -1.0}, "error_weight"),
        ({"budgte": 10}, "budgte"),
    ],
)
def test_bad_settings_name_the_field(settings, field):
    with pytest.raises(ParameterError, match=field):
        ModelFreeSettings.from_dict(settings)


def test_unknown_parameter_is_named():
    with pytest.raises(ParameterError, match="'X'"):
        optimise_gains(0.0, SMALL, parameters=("k", "X"), duration_s=6.0)
    with pytest.raises(ParameterError, match="budget"):
        optimise_torque_profile(0.0, {"budget": 0}, n_intervals=10, cycles=3)
    with pytest.raises(ParameterError, match="n_intervals"):
        optimise_torque_profile(0.0, SMALL, n_intervals=3, cycles=3)
    with pytest.raises(ParameterError, match="feedback"):
        optimise_torque_profile(0.0, SMALL, feedback="pid", n_intervals=10, cycles=3)
    with pytest.raises(ParameterError, match="last_cycles"):
        optimise_gains(0.0, {**SMALL, "last_cycles": 5}, duration_s=6.0)


def test_cli_rejects_budget_zero(capsys):
    from tacitarm.cli import main

    code = main(["reproduce", "modelfree", "--quick", "--budget", "0"])
    assert code != 0
    assert "budget" in capsys.readouterr().err


@pytest.mark.slow
def test_full_comparison():
    from tacitarm.experiments.modelfree import modelfree

    rep = modelfree(seed=1)
    doc = json.loads(to_json(rep))
    assert len(doc["rows"]) == 8
    assert "reaches" in rep.claim["statement"]
    for r in rep.rows:
        if r["method"] in ("cma_gains", "cma_torque"):
            assert r["cost_j"] <= r["start_cost_j"]
    text = to_text(rep)
    assert "Claim:" in text
