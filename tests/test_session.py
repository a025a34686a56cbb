"""The step-wise session (issue 23): K calls give the bits of one whole run."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

import tacitarm as ta
from tacitarm import ParameterError, RunSpec, Session, simulate_batch
from tacitarm.arm import kinematics

pytestmark = pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")

CENTRE_OUT = {
    "kind": "centre_out",
    "centre": [0.3, -0.3],
    "radius_m": 0.1,
    "n_targets": 4,
    "n_trials": 2,
    "hold_s": 0.5,
    "reach_s": 1.0,
    "dwell_s": 0.5,
    "back_s": 1.0,
    "seed": 1,
}


def spec(**kw) -> RunSpec:
    kw.setdefault("controller", "tacit")
    return RunSpec.from_dict(kw)


def split(total: int, k: int) -> list[int]:
    """``total`` steps in ``k`` calls of uneven length (the cuts fall anywhere in a cycle)."""
    cuts = [total * i // k for i in range(k + 1)]
    return [b - a for a, b in itertools.pairwise(cuts)]


def same(a, b) -> None:
    """Two BatchResults hold the same bits: final states, learned state, records, metrics."""
    assert [s["status"] for s in a.status] == [s["status"] for s in b.status]
    assert [s["t_stop_s"] for s in a.status] == [s["t_stop_s"] for s in b.status]
    for x, y in zip(a.final_q, b.final_q, strict=True):
        assert np.array_equal(x, y)
    for x, y in zip(a.final_qd, b.final_qd, strict=True):
        assert np.array_equal(x, y)
    for x, y in zip(a.learned_state, b.learned_state, strict=True):
        assert x.keys() == y.keys()
        for key in x:
            assert np.array_equal(x[key], y[key]), key
    if a.results is not None:
        for x, y in zip(a.results, b.results, strict=True):
            for key in ("q", "qd", "tau_fb", "tau_ff", "endpoint", "target", "t"):
                assert np.array_equal(getattr(x, key), getattr(y, key)), key
    ca, cb = a.cycle_columns(), b.cycle_columns()
    assert ca.keys() == cb.keys()
    for key in ca:
        assert np.array_equal(ca[key], cb[key], equal_nan=True), key


@pytest.mark.parametrize("k", [1, 7, 70000])
def test_seventy_seconds_in_k_calls_give_the_bits_of_one_run(k):
    """The paper's tacit run, 70 s at 1 ms, per-cycle record: K = 1, 7, 70000 calls."""
    s = spec(duration_s=70.0)
    whole = simulate_batch([s], record="cycles")
    session = Session(s, record="cycles")
    for steps in split(70000, k):
        session.advance(steps)
    assert session.steps.tolist() == [70000]
    same(session.result(), whole)


@pytest.mark.slow  # its field and centre-out sessions compile loops no default test needs
def test_delay_noise_field_and_centre_out_in_k_calls_give_the_same_bits():
    """Every part of the loop that keeps state between steps, recorded in full."""
    runs = [
        spec(
            duration_s=3.0,
            delay_s=0.03,
            motor_noise=0.05,
            seed=4,
            field={"kind": "curl", "b": 2.0},
        ),
        spec(
            duration_s=3.0,
            delay_s=0.01,
            motor_noise=0.02,
            seed=5,
            field={"kind": "curl", "b": 0.0},
        ),
        spec(
            duration_s=3.0, delay_s=0.0, motor_noise=0.0, seed=6, field={"kind": "curl", "b": 4.0}
        ),
    ]
    whole = simulate_batch(runs, record="full")
    session = Session(runs, record="full")
    for steps in split(3000, 7):
        session.advance(steps)
    same(session.result(), whole)
    co = [spec(controller="pd", task=CENTRE_OUT, duration_s=6.0)]
    whole = simulate_batch(co, record="cycles")
    session = Session(co, record="cycles")
    for steps in split(6000, 13):
        session.advance(steps)
    same(session.result(), whole)


def test_state_and_set_state_continue_with_the_same_bits():
    s = spec(duration_s=4.0, motor_noise=0.05, delay_s=0.02)
    a = Session(s, record="cycles")
    a.advance(1234)
    saved = a.state()
    a.advance(2766)
    b = Session(s, record="cycles")
    b.advance(17)  # somewhere else entirely
    b.set_state(saved)
    b.advance(2766)
    same(a.result(), b.result())
    assert set(saved) >= {"q", "qd", "controller.integral_", "noise_counter", "delay.q"}


def test_reset_starts_a_lane_afresh_while_the_others_go_on():
    runs = [spec(duration_s=4.0, seed=i, motor_noise=0.03) for i in range(3)]
    session = Session(runs, record="cycles")
    session.advance(1500)
    session.reset(1)
    assert session.steps.tolist() == [1500, 0, 1500]
    session.advance(2500)
    session.advance(0)
    # lane 1 ran 2500 steps from its start: as a fresh session of that run alone would
    alone = Session(runs[1], record="cycles")
    alone.advance(2500)
    assert np.array_equal(session.state()["q"][1], alone.state()["q"][0])
    assert np.array_equal(
        session.state()["controller.integral_"][1], alone.state()["controller.integral_"][0]
    )
    # a seeded reset gives the same bits every time
    session.reset(seed=[7, 8, 9])
    first = session.advance(800).observation
    session.reset(seed=[7, 8, 9])
    assert np.array_equal(session.advance(800).observation, first)


def test_external_torque_is_a_feedforward_command():
    """With the "external" controller, the plant gets only the torque given."""
    s = spec(controller="external", duration_s=2.0)
    session = Session(s, record="full")
    held = np.array([0.3, -0.2, 0.05])
    step = session.advance(1000, held)
    res = session.result().results[0]
    assert np.array_equal(res.tau_ff, np.broadcast_to(held, res.tau_ff.shape))
    assert np.all(res.tau_fb == 0.0)
    # the interval sums count it: |tau qd| summed over the joints and steps
    power = np.abs(res.tau_ff * res.qd).sum()
    assert step.window[0, 2] == pytest.approx(power, rel=1e-12)
    assert step.window[0, 5] == pytest.approx(power, rel=1e-12)
    assert step.window[0, 0] == 1000
    # the observation is the state now (no delay): angles, velocities, endpoint, target
    obs = session.observation()[0]
    assert np.array_equal(obs[:3], session.state()["q"][0])
    assert np.allclose(obs[6:8], kinematics.endpoint(s.to_run().arm.lengths, obs[:3]), atol=1e-15)


def test_the_observation_is_delayed_as_the_controller_sees_it():
    s = spec(duration_s=2.0, delay_s=0.05, controller="pd")
    session = Session(s, record="full")
    start = session.observation()[0].copy()
    session.advance(30)  # fewer steps than the delay: still the first sample
    assert np.array_equal(session.observation()[0], start)
    session.advance(70)
    res = session.result().results[0]
    obs = session.observation()[0]
    assert np.array_equal(obs[:3], res.q[100 - 50])
    assert np.array_equal(obs[6:8], res.endpoint[100 - 50])


def test_bad_input_is_named():
    session = Session(spec(duration_s=2.0))
    with pytest.raises(ParameterError, match="n_steps"):
        session.advance(-1)
    with pytest.raises(ParameterError, match=r"torque \[N m\] must have shape"):
        session.advance(1, np.zeros(4))
    with pytest.raises(ParameterError, match="finite"):
        session.advance(1, [0.0, np.nan, 0.0])
    with pytest.raises(ParameterError, match="lanes"):
        session.reset(3)
    with pytest.raises(ParameterError, match="unknown key 'x'"):
        session.set_state({"x": 1})
    with pytest.raises(ParameterError, match="records 'none'"):
        session.result()
    with pytest.raises(ParameterError, match="differs from runs\\[0\\] in its dt"):
        Session([spec(duration_s=2.0), spec(duration_s=2.0, dt_s=0.002)])
    full = Session(spec(duration_s=2.0), record="full")
    with pytest.raises(ParameterError, match="past its run's 2000 steps"):
        full.advance(2001)


def test_the_external_controller_is_a_registered_part():
    assert "external" in ta.CONTROLLERS
    run = spec(controller="external", duration_s=2.0).to_run()
    assert isinstance(run.controller, ta.ExternalTorque)


def _k_calls_equal_whole(runs_a, runs_b, total, k=7, record="full"):
    whole = simulate_batch(runs_a, record=record)
    session = Session(runs_b, record=record)
    for steps in split(total, k):
        session.advance(steps)
    same(session.result(), whole)


@pytest.mark.slow
def test_every_other_built_in_part_in_seven_calls_gives_the_same_bits():
    """FEL, state FEL, the torque replay, the scheduled and matrix fields, rk4, MuJoCo."""
    from tacitarm.controllers.fel import FELController
    from tacitarm.controllers.fel_state import StateFELController
    from tacitarm.controllers.replay import FeedforwardReplayController
    from tacitarm.engines.fields import ScheduledField, VelocityField
    from tacitarm.experiments.contrasts import ik_desired
    from tacitarm.experiments.forcefield_fel import ik_plan
    from tacitarm.paper import START_POSTURE, paper_arm, paper_gains, paper_task
    from tacitarm.tasks.centre_out import CentreOutTask

    arm, task = paper_arm(0.5), paper_task()
    plan = ik_desired(arm, task, nodes=64, substeps=4)
    _k_calls_equal_whole(
        [ta.Run(arm, FELController(plan), task, START_POSTURE, 4.0)],
        [ta.Run(arm, FELController(plan), task, START_POSTURE, 4.0)],
        4000,
    )
    co = CentreOutTask(n_trials=2, seed=0)
    splan = ik_plan(paper_arm(0.0), co, 2 * co.trial_duration)
    dur = 2 * co.trial_duration

    def state_fel():
        return ta.Run(paper_arm(0.0), StateFELController(splan), co, START_POSTURE, dur)

    _k_calls_equal_whole([state_fel()], [state_fel()], round(dur / 1e-3))
    rng = np.random.default_rng(0)
    tau = 0.2 * rng.normal(size=(50, 3))

    def replay(field):
        ctrl = FeedforwardReplayController(tau, 2.0, paper_gains())
        return ta.Run(arm, ctrl, task, START_POSTURE, 4.0, field=field, integrator="rk4")

    fields = (  # two kinds of field, two of each; one lane a session (many lanes are
        # tested above, and a loop of one lane compiles in about half the time of two)
        ScheduledField(((0, 4), (-4, 0)), (0, 1, 1), 2.0),
        ScheduledField(((0, 2), (-2, 0)), (1, 0, 1), 2.0),
        VelocityField(((0.0, 2.0), (-2.0, 0.0))),
        VelocityField(((1.0, 0.0), (0.0, 1.0))),
    )
    for field in fields:
        _k_calls_equal_whole([replay(field)], [replay(field)], 4000)
    pytest.importorskip("mujoco")
    mj = [spec(duration_s=4.0, engine="mujoco", motor_noise=0.02, seed=3)]
    _k_calls_equal_whole(mj, mj, 4000, record="cycles")


def test_restored_state_the_loop_must_never_see_is_refused():
    """A negative step count once crashed the process inside the compiled loop (review)."""
    session = Session([spec(duration_s=2.0), spec(duration_s=2.0)], record="full")
    session.advance(3)
    state = session.state()
    for column, value, match in (
        (1, -5, r"steps taken\) must lie in \[0, 2000\]"),
        (1, 2001, r"steps taken\) must lie in \[0, 2000\]"),
        (0, 99, "status codes"),
        (2, 3, "joint index"),
    ):
        bad = state["status"].copy()
        bad[:, column] = value
        with pytest.raises(ParameterError, match=match):
            session.set_state({"status": bad})
    q = state["q"].copy()
    q[0, 0] = np.nan
    with pytest.raises(ParameterError, match=r"state\['q'\] must be finite"):
        session.set_state({"q": q})
    with pytest.raises(TypeError, match="cannot be pickled"):
        import pickle

        pickle.dumps(session)


def test_lanes_seeds_and_starts_are_checked_before_the_loop():
    session = Session([spec(duration_s=2.0), spec(duration_s=2.0)], record="full")
    session.advance(1500, lanes=[1])
    session.advance(400, lanes=[0])  # the record's horizon is lane 0's, not lane 1's
    assert session.steps.tolist() == [400, 1500]
    assert session.advance(5, lanes=[]).window[:, 0].tolist() == [0.0, 0.0]
    session.reset([])
    with pytest.raises(ParameterError, match=r"q0 .* real numbers"):
        session.reset(q0=["a", "b", "c"])
    with pytest.raises(ParameterError, match=r"q0 .* real numbers"):
        session.reset(q0=[1j, 0, 0])
    with pytest.raises(ParameterError, match=r"seed must be at most 2\*\*63 - 1"):
        session.reset(seed=2**70)
    with pytest.raises(ParameterError, match="n_steps must be an integer in"):
        session.advance(2**63)
