"""Sensory delay and motor noise in the compiled loop (issue 11)."""

import numpy as np
import pytest

from tacitarm import ParameterError, Run, simulate, simulate_batch
from tacitarm.paper import START_POSTURE, make_controller, paper_arm, paper_task

pytestmark = pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")

KEYS = ("q", "qd", "tau_fb", "tau_ff")


def run(**kw):
    kw.setdefault("duration", 2.0)
    return simulate(paper_arm(0.5), make_controller("tacit"), paper_task(), START_POSTURE, **kw)


def test_zero_delay_gives_the_same_bits_as_no_delay():
    a, b = run(), run(delay=0.0)
    for key in KEYS:
        assert np.array_equal(getattr(a, key), getattr(b, key)), key


def test_zero_noise_changes_nothing_and_a_seed_gives_the_same_bits():
    a, b = run(), run(motor_noise=0.0, seed=3)
    for key in KEYS:
        assert np.array_equal(getattr(a, key), getattr(b, key)), key
    c, d, e = (
        run(motor_noise=0.05, seed=1),
        run(motor_noise=0.05, seed=1),
        run(motor_noise=0.05, seed=2),
    )
    assert np.array_equal(c.q, d.q)
    assert not np.array_equal(c.q, e.q) and not np.array_equal(c.q, a.q)


def test_delay_shifts_what_the_controller_sees():
    # a PD run with a 50 ms delay: the first 50 steps see the start, so the torque is constant
    res = simulate(
        paper_arm(0.0),
        make_controller("pd"),
        paper_task(),
        START_POSTURE,
        duration=1.0,
        delay=0.05,
    )
    assert np.all(res.tau_fb[:51] == res.tau_fb[0])
    assert np.any(res.tau_fb[51] != res.tau_fb[0])


@pytest.mark.parametrize(
    "integrator", ["semi_implicit_euler", pytest.param("rk4", marks=pytest.mark.slow)]
)
def test_compiled_equals_python_with_delay_and_noise(integrator):
    kw = {"duration": 0.5, "delay": 0.02, "motor_noise": 0.1, "seed": 7, "integrator": integrator}
    fast, slow = run(compiled=True, **kw), run(compiled=False, **kw)
    assert fast.settings["path"] == "compiled" and slow.settings["path"] == "python"
    for key in KEYS:
        np.testing.assert_allclose(getattr(fast, key), getattr(slow, key), rtol=0, atol=1e-10)


def test_batch_runs_keep_their_own_noise():
    arm, task = paper_arm(0.5), paper_task()
    runs = [
        Run(
            arm,
            make_controller("tacit"),
            task,
            START_POSTURE,
            2.0,
            motor_noise=0.05,
            seed=s,
            delay=0.01,
        )
        for s in (1, 2, 1)
    ]
    out = simulate_batch(runs, record="full", threads=2)
    one = run(motor_noise=0.05, seed=2, delay=0.01)
    assert np.array_equal(out.results[1].q, one.q)
    assert np.array_equal(out.results[0].q, out.results[2].q)


def test_bad_delay_and_noise_are_named():
    with pytest.raises(ParameterError, match=r"delay \[s\] = 0.0015 must be a whole number"):
        run(delay=0.0015)
    with pytest.raises(ParameterError, match=r"delay \[s\] must be <= 1.0"):
        run(delay=2.0)
    with pytest.raises(ParameterError, match=r"motor_noise \[-\] must be >= 0"):
        run(motor_noise=-0.1)
    with pytest.raises(ParameterError, match="seed must be"):
        run(motor_noise=0.1, seed=-1)
