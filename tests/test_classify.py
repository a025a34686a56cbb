"""Classes of runs whose class is known: the rules of tacitarm.sweeps.classify."""

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tacitarm import ParameterError, Run, simulate_batch
from tacitarm.paper import (
    START_POSTURE,
    make_controller,
    paper_arm,
    paper_gains,
    paper_task,
)
from tacitarm.sweeps.classify import CLASSES, classify_run, run_class_inputs

TWIN = (START_POSTURE[0] + 1e-9, *START_POSTURE[1:])


def _run(load=0.5, task=None, duration=70.0, q0=START_POSTURE, max_speed=1000.0):
    return Run(
        paper_arm(load),
        make_controller("tacit", paper_gains()),
        task or paper_task(),
        q0,
        duration,
        max_speed=max_speed,
    )


@pytest.fixture(scope="module")
def known():
    """Known runs and their twins (start 1e-9 rad away), in one batch (about 1 s)."""
    cases = {
        "paper_0.5kg": dict(load=0.5),
        "paper_0kg": dict(load=0.0),
        "load_1.0kg": dict(load=1.0),
        "short_10s": dict(load=0.5, duration=10.0),
        "direction2": dict(load=0.0, task=paper_task().tilted_deg(60)),
        "max_speed_1": dict(load=0.5, max_speed=1.0),
    }
    runs, twins = [], []
    for spec in cases.values():
        runs.append(_run(**spec))
        twins.append(_run(**spec, q0=TWIN))
    out = simulate_batch(runs + twins, record="cycles", threads=2)
    df = out.cycles()
    m = len(runs)
    result = {}
    for i, name in enumerate(cases):
        result[name] = (
            df[df.run == i],
            out.status[i],
            df[df.run == i + m],
            run_class_inputs(runs[i]),
        )
    return result


def _classify(known, name, twin=True):
    cyc, status, tw, geo = known[name]
    return classify_run(cyc, status, twin=tw if twin else None, **geo)


def test_paper_05kg_tacit_converges(known):
    cls, reason = _classify(known, "paper_0.5kg")
    assert cls == "converged", reason
    assert _classify(known, "paper_0kg")[0] == "converged"


def test_1kg_does_not_converge(known):
    cls, reason = _classify(known, "load_1.0kg")
    assert cls != "converged"
    assert cls in ("out_of_reach", "unsettled"), reason
    # without the twin the lost endpoint still names it
    assert _classify(known, "load_1.0kg", twin=False)[0] != "converged"


def test_10s_run_is_slow(known):
    cls, reason = _classify(known, "short_10s")
    assert cls == "slow", reason


def test_direction2_is_not_converged_and_its_twin_parts(known):
    cls, reason = _classify(known, "direction2")
    assert cls == "unsettled", reason
    assert "twin" in reason
    assert _classify(known, "direction2", twin=False)[0] == "unsettled"


def test_max_speed_run_diverged(known):
    cls, reason = _classify(known, "max_speed_1")
    assert cls == "diverged"
    assert "max_speed" in reason


def test_target_beyond_reach_is_out_of_reach(known):
    cyc, status, _, _geo = known["paper_0.5kg"]
    cls, reason = classify_run(cyc, status, reach_m=0.5, target_max_m=0.6)
    assert cls == "out_of_reach" and "reach" in reason


def test_every_class_is_documented_and_rules_on_synthetic_tables():
    def table(err, energy):
        return pd.DataFrame(
            {"cycle": np.arange(1, len(err) + 1), "error_rms_m": err, "energy_j": energy}
        )

    ok = {"status": "ok"}
    flat = table([0.05] * 8, [20.0] * 8)
    assert classify_run(flat, ok)[0] == "converged"
    falling = table(0.1 * 0.8 ** np.arange(8), [20.0] * 8)
    assert classify_run(falling, ok)[0] == "slow"
    wobbly = table([0.05, 0.1] * 4, [20.0, 30.0] * 4)
    assert classify_run(wobbly, ok)[0] == "unsettled"
    assert classify_run(table([0.9] * 8, [20.0] * 8), ok)[0] == "out_of_reach"
    assert classify_run(table([0.05], [20.0]), ok)[0] == "unsettled"
    assert classify_run(table([], []), ok)[0] == "diverged"
    assert classify_run(table([0.05, np.nan, 0.05], [1.0, 1.0, 1.0]), ok)[0] == "diverged"
    # the order of rows does not matter
    assert classify_run(falling.iloc[::-1], ok)[0] == "slow"
    assert set(CLASSES) == {"converged", "slow", "unsettled", "diverged", "out_of_reach"}


def test_bad_inputs_name_what_was_given():
    with pytest.raises(ParameterError, match="error_rms_m"):
        classify_run(pd.DataFrame({"energy_j": [1.0]}), {"status": "ok"})
    with pytest.raises(ParameterError, match="status"):
        classify_run(pd.DataFrame(), {"status": "weird"})
    with pytest.raises(ParameterError, match="status must be a mapping"):
        classify_run(pd.DataFrame(), "ok")


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.floats(min_value=-1e300, max_value=1e300, allow_nan=False, allow_infinity=False),
        min_size=2,
        max_size=8,
    )
)
def test_worst_relative_change_is_numpys_bit_for_bit(values):
    # the rules take the largest relative change of the last cycles in plain Python;
    # numpy's formula (as the rules were first written) gives the same float
    from tacitarm.sweeps.classify import _worst_rel_change

    x = np.array(values)
    with np.errstate(over="ignore"):
        ref = float((np.abs(np.diff(x)) / np.maximum(np.abs(x[1:]), 1e-300)).max())
    assert _worst_rel_change(values) == ref  # inf where a later value is 0 (1e-300)
