"""Force-field adaptation: the scheduled field and the experiment on a short protocol."""

import json

import numpy as np
import pytest

from conftest import layout_problems
from tacitarm import CentreOutTask, VelocityField, simulate
from tacitarm.engines.fields import ScheduledField
from tacitarm.experiments.forcefield import forcefield, path_deviation
from tacitarm.paper import START_POSTURE, make_controller, paper_arm
from tacitarm.reporting import to_json, to_text

pytestmark = pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")


@pytest.mark.slow  # centre-out with a scheduled field: a loop of its own to compile
def test_a_schedule_of_zeros_is_no_field_and_ones_is_the_field():
    task = CentreOutTask(n_trials=3)
    arm = paper_arm(0.0)
    kw = {"duration": 6.0}
    none = simulate(arm, make_controller("pd"), task, START_POSTURE, **kw)
    off = simulate(
        arm,
        make_controller("pd"),
        task,
        START_POSTURE,
        field=ScheduledField(((0, 4), (-4, 0)), (0, 0, 0), 2.0),
        **kw,
    )
    assert np.array_equal(none.q, off.q)
    on = simulate(
        arm,
        make_controller("pd"),
        task,
        START_POSTURE,
        field=ScheduledField(((0, 4), (-4, 0)), (1, 1, 1), 2.0),
        **kw,
    )
    curl = simulate(
        arm, make_controller("pd"), task, START_POSTURE, field=VelocityField.curl(4.0), **kw
    )
    np.testing.assert_allclose(on.q, curl.q, rtol=0, atol=1e-12)


def test_scheduled_field_compiled_equals_python():
    task = CentreOutTask(n_trials=2)
    field = ScheduledField(((0, 4), (-4, 0)), (0, 1), 2.0)
    args = (paper_arm(0.0), make_controller("tacit"), task, START_POSTURE)
    a = simulate(*args, duration=4.0, field=field, compiled=True)
    b = simulate(*args, duration=4.0, field=field, compiled=False)
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-10)


def test_short_protocol_end_to_end(tmp_path):
    r = forcefield(("pd", "tacit"), baseline=8, learning=8, washout=8, catch_every=4)
    assert list(r.phases[:8]) == ["baseline"] * 8 and (r.phases == "catch").sum() == 2
    for name in ("pd", "tacit"):
        c = r.curves[name]
        assert len(c["deviation_m"]) == len(c["error_rms_m"]) == 24
        assert np.all(np.isfinite(c["field_effect_m"]))
    s = r.summary()["tacit"]
    assert set(s) >= {"early_field_abs_deviation_m", "after_effect_mean_deviation_m"}
    data = json.loads(to_json(r))
    assert data["settings"]["learning"] == 8 and len(data["phases"]) == 24
    assert "pd" in to_text(r)
    pytest.importorskip("matplotlib")
    from tacitarm.plots.forcefield import forcefield_figure, make_forcefield_figures

    for name in ("pd", "tacit"):
        assert not layout_problems(forcefield_figure(r, name))
    paths = make_forcefield_figures(r, tmp_path)
    assert all(p.exists() for ps in paths.values() for p in ps)


def test_path_deviation_is_zero_for_a_straight_reach():
    task = CentreOutTask(n_trials=2)
    res = simulate(paper_arm(0.0), make_controller("pd"), task, START_POSTURE, duration=4.0)
    # replace the endpoint by the target itself: every reach is straight
    from dataclasses import replace

    straight = replace(res, endpoint=res.target.copy())
    np.testing.assert_allclose(path_deviation(straight, task), 0.0, atol=1e-12)


def test_bad_protocol_is_named():
    from tacitarm import ParameterError

    with pytest.raises(ParameterError, match="controllers must be one of"):
        forcefield(("nope",))
    with pytest.raises(ParameterError, match="learning must be"):
        forcefield(("pd",), learning=0)
