"""The delay and noise scales of tacit learning (short runs)."""

import json

import pytest

from tacitarm.experiments.sensorimotor import sensorimotor
from tacitarm.reporting import to_json, to_text


def test_short_scales_classify_every_run():
    r = sensorimotor(delays=(0.0, 0.03), noises=(0.0, 0.1), seeds=2, duration=10.0)
    assert len(r.rows) == 2 + 4
    assert {row["kind"] for row in r.rows} == {"delay", "noise"}
    assert all(isinstance(row["class"], str) and row["class"] for row in r.rows)
    # zero noise with any seed equals no noise
    zero = [row for row in r.rows if row["kind"] == "noise" and row["level"] == 0.0]
    assert zero[0]["energy_j"] == zero[1]["energy_j"] == r.rows[0]["energy_j"]
    data = json.loads(to_json(r))
    assert "first_failing_delay_s" in data and "delay 30 ms" in to_text(r)


@pytest.mark.slow
def test_the_paper_run_stops_converging_at_a_short_delay():
    r = sensorimotor(noises=())
    assert r.rows[0]["class"] == "converged"
    d = r.first_failing_delay()
    assert d is not None and d <= 0.02
