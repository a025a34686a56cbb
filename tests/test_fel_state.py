"""State-basis feedback-error learning (FEL (a) on centre-out reaching)."""

import numpy as np
import pytest

import tacitarm as ta
from tacitarm.arm import kinematics
from tacitarm.controllers.fel_state import (
    DesiredTable,
    StateFELController,
    StateFELGains,
    n_state_basis,
)
from tacitarm.experiments.forcefield_fel import ik_plan, make_fel_a
from tacitarm.paper import START_POSTURE, paper_arm
from tacitarm.tasks.centre_out import CentreOutTask

KEYS = ("q", "qd", "tau_fb", "tau_ff", "endpoint", "target")
TRIALS = 8


@pytest.fixture(scope="module")
def task():
    return CentreOutTask(n_trials=TRIALS, seed=0)


@pytest.fixture(scope="module")
def plan(task):
    return ik_plan(paper_arm(0.0), task, TRIALS * task.trial_duration)


def test_the_plan_follows_the_target_from_the_start_posture(plan, task):
    assert plan.nodes == round(TRIALS * task.trial_duration / plan.step) + 1
    np.testing.assert_allclose(plan.q[0], START_POSTURE, atol=1e-12)
    t = np.arange(plan.nodes) * plan.step
    p = kinematics.endpoint(paper_arm(0.0).lengths, plan.q)
    r, _, _ = task.evaluate(t)
    after = t >= task.hold
    assert np.abs(p - r)[after].max() < 1e-5
    assert np.abs(plan.qd[0]).max() < 1e-9  # starts at rest


@pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")
@pytest.mark.parametrize("k", [0.0, 5.0], ids=["joint-space", "with-task-term"])
def test_compiled_equals_python(plan, task, k):
    arm = paper_arm(0.0)
    gains = StateFELGains(k=k)
    fast_c, slow_c = StateFELController(plan, gains), StateFELController(plan, gains)
    kw = {"duration": 1.0, "integrator": "semi_implicit_euler"}
    fast = ta.simulate(arm, fast_c, task, START_POSTURE, compiled=True, **kw)
    slow = ta.simulate(arm, slow_c, task, START_POSTURE, compiled=False, **kw)
    assert fast.settings["path"] == "compiled" and slow.settings["path"] == "python"
    for key in KEYS:
        np.testing.assert_allclose(
            getattr(fast, key), getattr(slow, key), rtol=0, atol=1e-10, err_msg=key
        )
    np.testing.assert_allclose(
        fast.learned_state["weights_"], slow.learned_state["weights_"], rtol=0, atol=1e-10
    )
    np.testing.assert_array_equal(fast_c.weights_, fast.learned_state["weights_"])
    np.testing.assert_array_equal(slow_c.weights_, slow.learned_state["weights_"])
    assert fast_c.weights_.shape == (n_state_basis(3), 3) == (19, 3)
    assert np.abs(fast_c.weights_).max() > 0.01


@pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")
def test_learning_reduces_the_error_over_trials(plan, task):
    arm = paper_arm(0.0)
    errs = {}
    for eta in (0.0, 2.0):
        c = StateFELController(plan, StateFELGains(eta=eta))
        res = ta.simulate(arm, c, task, START_POSTURE, duration=TRIALS * task.trial_duration)
        errs[eta] = ta.cycle_metrics(res).error_rms
    # without learning the arm sags ~0.15 m under gravity; the learned feedforward carries it
    assert errs[2.0][-1] < 0.2 * errs[0.0][-1]
    # and keeps improving over the trials (each to a new target)
    assert np.mean(errs[2.0][-3:]) < 0.5 * errs[2.0][0]


def test_basis_and_table_reading(plan):
    c = StateFELController(plan)
    phi = c.basis(1.234)
    assert phi.shape == (19,) and phi[0] == 1.0
    q, qd, qdd = plan.at(1.234)
    a = np.cumsum(q)
    np.testing.assert_allclose(phi[1:7:2], np.cos(a))
    np.testing.assert_allclose(phi[2:7:2], np.sin(a))
    np.testing.assert_allclose(phi[7:10], qdd / 10.0)
    np.testing.assert_allclose(phi[10:13], qd)
    np.testing.assert_allclose(phi[13:16], np.cos(q[1]) * qdd / 10.0)
    # linear between rows, held after the last
    k = 100
    mid = plan.at((k + 0.25) * plan.step)[0]
    np.testing.assert_allclose(mid, 0.75 * plan.q[k] + 0.25 * plan.q[k + 1], atol=1e-12)
    np.testing.assert_array_equal(plan.at(plan.duration + 5.0)[0], plan.q[-1])


def test_state_round_trip_reset_and_describe(plan):
    c = StateFELController(plan)
    w = np.arange(57.0).reshape(19, 3)
    c.set_state({"weights_": w})
    np.testing.assert_array_equal(c.get_state()["weights_"], w)
    np.testing.assert_array_equal(c.kernel().state[0], w)
    np.testing.assert_allclose(c.feedforward_at(0.3)[0], c.basis(0.3) @ w)
    c.reset()
    assert not np.any(c.weights_)
    d = c.describe()
    assert d["kind"] == "fel_state" and d["desired"]["source"] == "ik-nullspace-centre-out"
    assert d["gains"]["eta"] == 0.5
    with pytest.raises(ta.ParameterError, match="unknown state"):
        c.set_state({"nope": w})


def test_factory_and_bad_input(task):
    c = make_fel_a(0.0, task, 4.0)
    assert isinstance(c, StateFELController) and c.desired.duration >= 4.0
    assert c.gains.eta == 2.0
    with pytest.raises(ta.ParameterError, match="DesiredTable"):
        StateFELController("x")
    with pytest.raises(ta.ParameterError, match="joints"):
        StateFELController(c.desired, StateFELGains(Kp=(1.0, 1.0), Kd=(0.1, 0.1)))
    with pytest.raises(ta.ParameterError, match="qdd"):
        DesiredTable(np.zeros((3, 2)), np.zeros((3, 2)), np.zeros((2, 2)), 0.1)
    with pytest.raises(ta.ParameterError, match="CentreOutTask"):
        ik_plan(paper_arm(0.0), "line", 1.0)
