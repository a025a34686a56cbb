"""Determinism, persistence, bad input and divergence."""

import numpy as np
import pytest

import tacitarm
from tacitarm import ParameterError, SimulationDiverged, SimulationResult, simulate
from tacitarm.arm.model import ArmParams, Segment
from tacitarm.controllers.feedback import TacitLearningController, TaskSpaceGains
from tacitarm.paper import (
    START_POSTURE,
    make_controller,
    paper_arm,
    paper_task,
    scenario,
)


def test_same_input_same_bits():
    a = scenario("tacit-0.5kg").run(duration=10.0)
    b = scenario("tacit-0.5kg").run(duration=10.0)
    for name in ("q", "qd", "endpoint", "target", "tau_fb", "tau_ff"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_save_and_load_round_trip(tmp_path):
    res = scenario("tacit-0kg").run(duration=2.0)
    path = res.save(tmp_path / "run.npz")
    back = SimulationResult.load(path)
    for name in ("t", "q", "qd", "endpoint", "target", "tau_fb", "tau_ff", "final_q"):
        assert np.array_equal(getattr(res, name), getattr(back, name)), name
    assert back.arm == res.arm and back.task == res.task
    assert back.controller == res.controller and back.settings == res.settings
    assert back.meta["scenario"] == "tacit-0kg"


def test_result_arrays_are_read_only():
    res = scenario("pd-0kg").run(duration=0.1)
    with pytest.raises(ValueError):
        res.q[0, 0] = 1.0


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"length": 0.0, "mass": 1.0, "com": 0.0, "inertia": 0.0}, "length"),
        ({"length": 0.3, "mass": -1.0, "com": 0.1, "inertia": 0.0}, "mass"),
        ({"length": 0.3, "mass": 1.0, "com": 0.4, "inertia": 0.0}, "com"),
        ({"length": 0.3, "mass": 1.0, "com": 0.1, "inertia": float("nan")}, "inertia"),
    ],
)
def test_bad_segment_names_field(kwargs, field):
    with pytest.raises(ParameterError, match=field):
        Segment(**kwargs)


def test_bad_simulation_input_names_field():
    arm, task = paper_arm(), paper_task()
    ctrl = make_controller("pd")
    with pytest.raises(ParameterError, match=r"dt \[s\] must be > 0"):
        simulate(arm, ctrl, task, START_POSTURE, duration=1.0, dt=0.0)
    with pytest.raises(ParameterError, match="dt"):
        simulate(arm, ctrl, task, START_POSTURE, duration=1.0, dt=-1e-3)
    with pytest.raises(ParameterError, match=r"q0 \[rad\] must have shape \(3\)"):
        simulate(arm, ctrl, task, [0.0, 1.0], duration=1.0)
    with pytest.raises(ParameterError, match=r"q0 \[rad\] must be finite"):
        simulate(arm, ctrl, task, [0.0, np.inf, 0.0], duration=1.0)
    with pytest.raises(ParameterError, match="integrator must be one of"):
        simulate(arm, ctrl, task, START_POSTURE, duration=1.0, integrator="euler")
    with pytest.raises(ParameterError, match="engine must be one of"):
        simulate(arm, ctrl, task, START_POSTURE, duration=1.0, engine="bullet")
    with pytest.raises(ParameterError, match="whole number of steps"):
        simulate(arm, ctrl, task, START_POSTURE, duration=1.0005, dt=1e-3)
    with pytest.raises(ParameterError, match="segments must hold at least 2"):
        ArmParams(arm.segments[:1])


def test_unstable_step_is_refused():
    with pytest.raises(ParameterError, match=r"dt \[s\] = 0.1 is unstable.*must be below"):
        simulate(
            paper_arm(),
            make_controller("high_gain_pd"),
            paper_task(),
            START_POSTURE,
            duration=1.0,
            dt=0.1,
        )


def test_unknown_keys_raise():
    with pytest.raises(ParameterError, match=r"unknown key\(s\) \['colour'\]"):
        ArmParams.from_dict({**paper_arm().to_dict(), "colour": "red"})
    with pytest.raises(TypeError):
        tacitarm.LineTask(p3=(0, 0))


def test_target_out_of_reach_warns():
    far = tacitarm.LineTask(p1=(0.9, -0.1), p2=(0.3, -0.3))
    with pytest.warns(tacitarm.TacitarmWarning, match="beyond the arm's reach"):
        simulate(paper_arm(), make_controller("pd"), far, START_POSTURE, duration=0.01)


class Kick(tacitarm.Controller):
    def compute(self, obs):
        tau = np.zeros(3)
        if obs.t >= 0.2:
            tau[2] = 1e6
        return tacitarm.ControlOutput(tau, np.zeros(3))


@pytest.mark.parametrize("compiled", [False])
def test_divergence_says_when_and_where(compiled):
    with pytest.raises(SimulationDiverged) as info:
        simulate(paper_arm(), Kick(), paper_task(), START_POSTURE, duration=1.0, compiled=compiled)
    exc = info.value
    assert exc.joint_name == "wrist" and exc.time == pytest.approx(0.201)
    assert "t = 0.201 s" in str(exc) and "wrist" in str(exc)
    assert exc.partial.t[-1] == pytest.approx(0.2)


def test_compiled_divergence_keeps_partial_result():
    huge = tacitarm.TaskSpaceGains(neutral=START_POSTURE, k=20.0, C=(0.0, 0.0, 5e4))
    with pytest.raises(SimulationDiverged) as info:
        simulate(
            paper_arm(),
            tacitarm.TacitLearningController(huge),
            paper_task(),
            START_POSTURE,
            duration=20.0,
            max_speed=200.0,
        )
    exc = info.value
    assert 0.0 < exc.time < 20.0
    assert exc.partial.settings["path"] == "compiled"
    assert len(exc.partial.t) == round(exc.time / 1e-3) - 1 or len(exc.partial.t) == round(
        exc.time / 1e-3
    )


def test_compiled_target_matches_the_task():
    # the compiled loop advances the target's sine by rotations, resynchronised
    # every 1024 steps; it must agree with the task's own formula to rounding
    res = scenario("tacit-0kg").run(duration=70.0)
    np.testing.assert_allclose(res.target, res.task.target(res.t), rtol=0, atol=1e-13)


def test_saved_result_reruns_to_the_same_bits(tmp_path):
    from tacitarm.controllers.feedback import controller_from_description

    res = scenario("tacit-0.5kg").run(duration=6.0)
    back = SimulationResult.load(res.save(tmp_path / "run.npz"))
    again = simulate(back.arm, controller_from_description(back.controller), back.task,
                     back.q[0], back.qd[0], duration=back.settings["duration"],
                     dt=back.settings["dt"], integrator=back.settings["integrator"])  # fmt: skip
    assert np.array_equal(again.q, res.q) and np.array_equal(again.tau_ff, res.tau_ff)


@pytest.mark.parametrize("integrator", ["semi_implicit_euler", "rk4"])
def test_batch_step_check_bound_is_never_below_the_exact_margin(rng, integrator):
    """The trace bound that lets a batch skip eigenvalues is an upper bound, posture by posture."""
    import importlib

    sim = importlib.import_module("tacitarm.simulation.stability")
    arm = paper_arm(0.5)
    R = 200
    k = rng.uniform(0.0, 5000.0, R)
    A = rng.uniform(0.0, 50.0, (R, 3))
    B = rng.uniform(0.0, 5.0, (R, 3))
    q0 = tuple(START_POSTURE)
    bound = sim._margin_bound(arm, q0, 1e-3, integrator, k, A, B)
    exact, *_ = sim._margins(arm, q0, 1e-3, integrator, k, A, B)
    assert bound.shape == exact.shape == (R, sim.N_CHECK_POSTURES + 1)
    assert np.all(bound >= exact * (1.0 - 1e-12))
    assert np.any(exact >= 1.0) and np.any(bound < 1.0)  # both sides of the limit are seen


def test_batch_step_check_names_the_unstable_run_among_stable_ones():
    arm, task = paper_arm(0.5), paper_task()
    gains = [TaskSpaceGains(START_POSTURE, k, 0.0, 0.01, 0.15) for k in (20.0, 20.0, 1e7, 20.0)]
    runs = [tacitarm.Run(arm, TacitLearningController(g), task, START_POSTURE, 1.0) for g in gains]
    with pytest.raises(ParameterError, match=r"runs\[2\]: dt \[s\] = 0.001 is unstable"):
        tacitarm.simulate_batch(runs)
