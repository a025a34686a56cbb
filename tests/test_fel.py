"""Feedback-error learning: kernel against numpy law, learned state, learning, input checks."""

import math

import numpy as np
import pytest

import tacitarm as ta
from tacitarm.controllers.fel import DesiredTrajectory, FELController, FELGains
from tacitarm.experiments.contrasts import ik_desired, ik_residuals
from tacitarm.paper import START_POSTURE, make_controller, paper_arm, paper_task

KEYS = ("q", "qd", "tau_fb", "tau_ff", "endpoint", "target")


@pytest.fixture(scope="module")
def plan():
    """FEL (a)'s desired trajectory for the paper's task, on a coarse table (fast to build)."""
    return ik_desired(paper_arm(0.5), paper_task(), nodes=64, substeps=4)


def test_the_ik_plan_follows_the_target_and_repeats(plan):
    arm, task = paper_arm(0.5), paper_task()
    res = ik_residuals(plan, arm, task)
    assert res["endpoint_rms_m"] < 1e-6
    # the plan's velocities are its angles' derivative (periodic central difference)
    h = plan.period / plan.nodes
    fd = (np.roll(plan.q, -1, 0) - np.roll(plan.q, 1, 0)) / (2 * h)
    assert np.abs(fd - plan.qd).max() < 0.02 * np.abs(plan.qd).max()
    # the null-space pull keeps the wrist near neutral
    assert np.abs(plan.q[:, 2]).max() < math.radians(15)


@pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")
@pytest.mark.parametrize(
    "integrator", ["semi_implicit_euler", pytest.param("rk4", marks=pytest.mark.slow)]
)
@pytest.mark.parametrize("k", [0.0, 5.0], ids=["joint-space", "with-task-term"])
def test_compiled_equals_python(plan, integrator, k):
    arm, task = paper_arm(0.5), paper_task()
    gains = FELGains(k=k, n_harmonics=4)
    fast_c, slow_c = FELController(plan, gains), FELController(plan, gains)
    kw = {"duration": 2.0, "integrator": integrator}
    fast = ta.simulate(arm, fast_c, task, START_POSTURE, compiled=True, **kw)
    slow = ta.simulate(arm, slow_c, task, START_POSTURE, compiled=False, **kw)
    assert fast.settings["path"] == "compiled" and slow.settings["path"] == "python"
    for key in KEYS:
        np.testing.assert_allclose(
            getattr(fast, key), getattr(slow, key), rtol=0, atol=1e-10, err_msg=key
        )
    # the learned weights too, on the result and on the controller
    np.testing.assert_allclose(
        fast.learned_state["weights_"], slow.learned_state["weights_"], rtol=0, atol=1e-12
    )
    np.testing.assert_array_equal(fast_c.weights_, fast.learned_state["weights_"])
    np.testing.assert_array_equal(slow_c.weights_, slow.learned_state["weights_"])
    assert fast_c.weights_.shape == (9, 3) and np.abs(fast_c.weights_).max() > 0.1


@pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")
@pytest.mark.slow
def test_batch_and_mujoco_agree(plan):
    """A batch (2-D table and weights stacked over runs) gives each run's own bits; MuJoCo too."""
    pytest.importorskip("mujoco")
    task = paper_task()
    loads = (0.0, 0.5)
    runs = [ta.Run(paper_arm(ld), FELController(plan), task, START_POSTURE, 2.0) for ld in loads]
    out = ta.simulate_batch(runs, threads=2)
    for ld, state in zip(loads, out.learned_state, strict=True):
        c = FELController(plan)
        ta.simulate(paper_arm(ld), c, task, START_POSTURE, duration=2.0)
        np.testing.assert_array_equal(state["weights_"], c.weights_)
    a, b = FELController(plan), FELController(plan)
    kw = {"duration": 1.0, "engine": "mujoco"}
    ra = ta.simulate(paper_arm(0.5), a, task, START_POSTURE, compiled=True, **kw)
    rb = ta.simulate(paper_arm(0.5), b, task, START_POSTURE, compiled=False, **kw)
    assert ra.settings["path"] == "compiled"
    np.testing.assert_allclose(ra.q, rb.q, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a.weights_, b.weights_, rtol=0, atol=1e-12)


@pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")
def test_fel_with_one_constant_basis_function_is_tacit_learning():
    """The paper's "special form of FEL": H = 0, the task-space term and eq. 2's gains."""
    arm, task = paper_arm(0.5), paper_task()
    neutral = np.tile(START_POSTURE, (4, 1))
    desired = DesiredTrajectory(neutral, np.zeros((4, 3)), task.period, "neutral")
    gains = FELGains(Kp=(0.0, 0.0, 0.05), Kd=0.01, k=20.0, eta=0.15, n_harmonics=0)
    fel = ta.simulate(arm, FELController(desired, gains), task, START_POSTURE, duration=4.0)
    tacit = ta.simulate(arm, make_controller("tacit"), task, START_POSTURE, duration=4.0)
    for key in KEYS:
        np.testing.assert_allclose(
            getattr(fel, key), getattr(tacit, key), rtol=0, atol=1e-10, err_msg=key
        )
    np.testing.assert_allclose(
        fel.learned_state["weights_"][0], 0.15 * tacit.learned_state["integral_"], atol=1e-12
    )


def test_basis_is_the_fourier_series_of_the_phase(plan):
    c = FELController(plan, FELGains(n_harmonics=5))
    t = 0.37
    th = 2 * math.pi * t / plan.period
    want = [1.0]
    for m in range(1, 6):
        want += [math.cos(m * th), math.sin(m * th)]
    np.testing.assert_allclose(c.basis(t), want, atol=1e-14)
    np.testing.assert_allclose(c.basis(t + 3 * plan.period), want, atol=1e-12)


def test_desired_table_is_read_periodically_and_linearly():
    q = np.array([[0.0], [1.0], [2.0], [3.0]])
    d = DesiredTrajectory(q, 2 * q, 2.0)
    a, b = d.at([0.0, 0.25, 1.75, 2.25])
    np.testing.assert_allclose(a[:, 0], [0.0, 0.5, 1.5, 0.5])
    np.testing.assert_allclose(b[:, 0], [0.0, 1.0, 3.0, 1.0])


@pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")
def test_state_round_trip_reset_and_continuation(plan):
    arm, task = paper_arm(0.5), paper_task()
    c = FELController(plan)
    assert not np.any(c.weights_)
    ta.simulate(arm, c, task, START_POSTURE, duration=4.0)
    learned = c.get_state()
    assert set(learned) == {"weights_"} and np.any(learned["weights_"])
    learned["weights_"][0, 0] += 1.0  # a copy: the controller is not touched
    assert c.weights_[0, 0] != learned["weights_"][0, 0]
    other = FELController(plan)
    other.set_state(c.get_state())
    np.testing.assert_array_equal(other.weights_, c.weights_)
    np.testing.assert_array_equal(other.kernel().state[0], c.weights_)
    # continuing (reset=False) starts from the learned weights: the first feedforward is theirs
    w = c.weights_.copy()
    res = ta.simulate(arm, c, task, START_POSTURE, duration=2.0, reset=False)
    np.testing.assert_allclose(res.tau_ff[0], c.basis(0.0) @ w, atol=1e-12)
    # a frozen controller replays its weights without changing them
    frozen = FELController(plan, learning=False)
    frozen.set_state({"weights_": w})
    res = ta.simulate(arm, frozen, task, START_POSTURE, duration=2.0, reset=False)
    np.testing.assert_array_equal(frozen.weights_, w)
    np.testing.assert_allclose(res.tau_ff[0], frozen.basis(0.0) @ w, atol=1e-12)
    c.reset()
    assert not np.any(c.weights_)


@pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")
def test_learning_reduces_the_error(plan):
    arm, task = paper_arm(0.5), paper_task()
    errs = {}
    for eta in (0.0, 0.5):
        res = ta.simulate(
            arm, FELController(plan, FELGains(eta=eta)), task, START_POSTURE, duration=10.0
        )
        m = ta.cycle_metrics(res)
        errs[eta] = m.error_rms
        shares = m.share_fb
    assert errs[0.5][-1] < 0.25 * errs[0.0][-1]
    assert errs[0.5][-1] < 0.5 * errs[0.5][0]
    assert shares[-1] < shares[0]  # the feedback hands its work to the feedforward


def test_describe_names_the_plan_and_gains(plan):
    d = FELController(plan).describe()
    assert d["kind"] == "fel" and d["learning"] is True
    assert d["desired"] == {"source": "ik-nullspace", "period": 2.0, "nodes": 64}
    assert FELGains.from_dict(d["gains"]) == FELGains()


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: DesiredTrajectory(np.zeros((1, 3)), np.zeros((1, 3)), 2.0), "at least 2 rows"),
        (lambda: DesiredTrajectory(np.zeros((4, 3)), np.zeros((4, 2)), 2.0), "desired qd"),
        (lambda: DesiredTrajectory(np.zeros((4, 3)), np.zeros((4, 3)), 0.0), "period"),
        (lambda: DesiredTrajectory(np.full((4, 3), np.nan), np.zeros((4, 3)), 2.0), "finite"),
        (lambda: FELGains(Kp=(1.0, -1.0, 0.0)), "Kp"),
        (lambda: FELGains(Kd=(1.0, 1.0)), "Kd"),
        (lambda: FELGains(eta=-0.1), "eta"),
        (lambda: FELGains(n_harmonics=-1), "n_harmonics"),
        (lambda: FELGains(n_harmonics=2.5), "n_harmonics"),
        (lambda: FELGains().replace(C=0.1), "unknown gain"),
    ],
)
def test_bad_parameters_are_named(build, match):
    with pytest.raises(ta.ParameterError, match=match):
        build()


def test_bad_controller_input_is_named(plan):
    with pytest.raises(ta.ParameterError, match="DesiredTrajectory"):
        FELController(np.zeros((4, 3)))
    with pytest.raises(ta.ParameterError, match="2 joints"):
        FELController(plan, FELGains(Kp=(1.0, 1.0), Kd=0.1))
    with pytest.raises(ta.ParameterError, match="learning"):
        FELController(plan, learning=1)
    c = FELController(plan)
    with pytest.raises(ta.ParameterError, match="unknown state"):
        c.set_state({"integral_": np.zeros(3)})
    with pytest.raises(ta.ParameterError, match=r"weights_ .*shape \(17, 3\)"):
        c.set_state({"weights_": np.zeros((3, 3))})
    with pytest.raises(ta.ParameterError, match="controller is built for 3 joints"):
        arm2 = ta.ArmParams(paper_arm(0.0).segments[:2])
        ta.simulate(arm2, c, paper_task(), (0.0, 1.5), duration=0.01)
