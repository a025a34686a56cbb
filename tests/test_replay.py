"""The torque-table replay (Table 2's evaluation) on the compiled loop and on the Python loop.

The compiled replay (:func:`tacitarm.controllers._kernels.replay_step`) picks
the table's row and the reference between nodes with the operations of
:meth:`FeedforwardReplayController.compute`, so the feedforward is the same
bits; its feedback is the compiled eq. 1 (:func:`task_space_step`, fused
multiply-adds), the Python one :func:`eq1_feedback` in numpy: they differ by
a few roundings of eq. 1's terms a step, as for the other controllers
(``tests/test_kernels.py``). No casadi needed here: the table is synthetic.
"""

import numpy as np
import pytest
from numba import njit

from tacitarm import simulate
from tacitarm.arm import kinematics
from tacitarm.controllers._kernels import replay_step
from tacitarm.controllers.base import Observation, runs_own_kernel
from tacitarm.controllers.replay import FeedforwardReplayController
from tacitarm.paper import START_POSTURE, make_controller, paper_arm, paper_gains, paper_task

K = 50


@njit
def _one_step(params, state, t, dt, q, qd, p, jac, r):
    fb, ff, zero = np.empty(3), np.empty(3), np.zeros(2)
    replay_step(3, t, dt, q, qd, p, jac, r, zero, zero, params, state, fb, ff)
    return fb, ff


def _table(rng):
    """A torque table and a reference orbit (K nodes), recorded from a PD run."""
    task = paper_task()
    pd = simulate(paper_arm(0.5), make_controller("pd"), task, START_POSTURE,
                  duration=task.period)  # fmt: skip
    rows = np.arange(K) * (pd.q.shape[0] // K)
    tau = 0.5 * pd.tau_fb[rows] + 0.02 * rng.normal(size=(K, 3))
    return tau, (pd.q[rows], pd.qd[rows]), pd.q[0], pd.qd[0]


@pytest.mark.parametrize("about_orbit", [False, True])
def test_one_step_equals_compute(rng, about_orbit):
    """Row by row the same feedforward bits; eq. 1 within 8 roundings of its terms."""
    tau, ref, _, _ = _table(rng)
    gains = paper_gains()
    ctrl = FeedforwardReplayController(tau, 2.0, gains, ref if about_orbit else None)
    assert runs_own_kernel(ctrl)
    kern = ctrl.kernel()
    L = paper_arm(0.0).lengths
    A, B = np.asarray(gains.A), np.asarray(gains.B)
    q_big = np.abs(ref[0]).max() if about_orbit else np.abs(gains.neutral).max()
    qd_big = np.abs(ref[1]).max() if about_orbit else 0.0
    # steps through every row, on node times (the phase's 1e-9 guard) and between them
    times = np.concatenate([np.arange(4000) * 1e-3, np.arange(2 * K + 1) * (2.0 / K)])
    for t in times:
        q, qd, r = rng.normal(size=3), rng.normal(size=3), 0.1 * rng.normal(size=2)
        p, jac = kinematics.endpoint(L, q), kinematics.jacobian(L, q)
        fb0, ff0 = ctrl.compute(Observation(t, q, qd, p, r, jac, 1e-3))
        fb1, ff1 = _one_step(kern.params, kern.state, t, 1e-3, q, qd, p, jac, r)
        np.testing.assert_array_equal(ff1, ff0)
        dp = np.abs(p - r)
        scale = (
            gains.k * (np.abs(jac[0]) * dp[0] + np.abs(jac[1]) * dp[1])
            + A * (np.abs(q) + q_big)
            + B * (np.abs(qd) + qd_big)
        )
        assert np.all(np.abs(fb1 - fb0) <= 8 * np.spacing(scale)), t


@pytest.mark.parametrize("about_orbit", [False, True])
def test_compiled_replay_equals_python_replay(rng, about_orbit):
    tau, ref, q0, qd0 = _table(rng)
    task = paper_task()
    runs = {}
    for compiled in (True, False):
        ctrl = FeedforwardReplayController(tau, task.period, paper_gains(),
                                           ref if about_orbit else None)  # fmt: skip
        runs[compiled] = simulate(paper_arm(0.5), ctrl, task, q0, qd0, duration=2 * task.period,
                                  compiled=compiled)  # fmt: skip
    fast, slow = runs[True], runs[False]
    assert fast.settings["path"] == "compiled" and slow.settings["path"] == "python"
    assert fast.learned_state == {} and slow.learned_state == {}
    # the same row of the table at every step, on both paths
    np.testing.assert_array_equal(fast.tau_ff, slow.tau_ff)
    # eq. 1 rounds differently (fused multiply-adds), and so do the kinematics and the
    # target: ~1e-13 after 4000 closed-loop steps held on the orbit
    for key in ("q", "qd", "tau_fb", "endpoint", "target"):
        np.testing.assert_allclose(
            getattr(fast, key), getattr(slow, key), rtol=0, atol=1e-10, err_msg=key
        )


def test_kernel_leaves_the_controller_as_it_was(rng):
    """The kernel's work arrays are fresh each call and named nowhere."""
    tau, ref, _, _ = _table(rng)
    ctrl = FeedforwardReplayController(tau, 2.0, paper_gains(), ref)
    a, b = ctrl.kernel(), ctrl.kernel()
    assert a.state_names == () and len(a.state) == 3
    assert all(x is not y for x, y in zip(a.state, b.state, strict=True))
    assert ctrl.get_state() == {}
    np.testing.assert_array_equal(a.params[5], tau)
    assert a.params[9] is True and a.params[8] == 2.0
