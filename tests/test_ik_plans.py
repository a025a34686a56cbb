"""The compiled kinematic plans against the numpy formulas they replaced (tacitarm.arm.inverse).

Both plans are written twice: once compiled (the path every caller takes) and
once as the numpy formula of the resolved rate (``ik_rate``, which the
force-field experiment still integrates in Python) or of the damped least
squares step. The tolerances: the two do the same operations in another order
(``(I - J^+ J) z`` as ``z - J^T (J J^T)^-1 J z``; a closed-form 2 x 2 inverse
instead of LAPACK's), so they part by rounding, a few ulp a step; over the
plan's thousands of steps, contracting towards the target and the neutral
posture, that stays below 1e-12 rad (measured: 2e-16 rad on the angles and
4e-14 rad/s on the rates of the paper's plan).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tacitarm import ParameterError
from tacitarm.arm import inverse, kinematics
from tacitarm.experiments.contrasts import ik_desired, ik_rate, rk4_step
from tacitarm.optimal._guess import ik_guess
from tacitarm.paper import START_POSTURE, paper_arm, paper_task
from tacitarm.tasks.line import LineTask


def _numpy_plan(arm, task, nodes, substeps, warm, neutral, pull, correction):
    """FEL (a)'s plan by the numpy resolved rate and RK4 step, as ik_desired computed it."""
    L = arm.lengths
    q0 = np.array(neutral, dtype=float)
    q = q0.copy()
    h = task.period / (nodes * substeps)

    def rate(t, th):
        r, rd, _ = task.evaluate(t)
        return ik_rate(L, th, r, rd, q0, correction, pull)

    out_q, out_qd = np.empty((nodes, 3)), np.empty((nodes, 3))
    t = 0.0
    for step in range((warm + 1) * nodes * substeps):
        row = step - warm * nodes * substeps
        if row >= 0 and row % substeps == 0:
            out_q[row // substeps] = q
            out_qd[row // substeps] = rate(t, q)
        _, q = rk4_step(rate, t, q, h)
        t = (step + 1) * h
    return out_q, out_qd


@pytest.mark.parametrize(
    ("tilt", "substeps", "warm", "neutral", "pull", "correction"),
    [
        (0.0, 1, 1, START_POSTURE, 5.0, 50.0),
        (0.0, 2, 2, (0.3, 1.2, -0.4), 1.0, 20.0),
        (math.radians(60), 2, 1, START_POSTURE, 12.0, 80.0),  # RK4 stable: h kappa = 2
    ],
)
def test_the_compiled_resolved_rate_plan_equals_the_numpy_formula(
    tilt, substeps, warm, neutral, pull, correction
):
    arm = paper_arm(0.5)
    base = paper_task()
    task = LineTask(p1=base.p1, p2=base.p2, frequency=base.frequency, tilt=tilt)
    plan = ik_desired(
        arm,
        task,
        neutral=neutral,
        nodes=40,
        pull=pull,
        correction=correction,
        warmup_cycles=warm,
        substeps=substeps,
    )
    q, qd = _numpy_plan(arm, task, 40, substeps, warm, neutral, pull, correction)
    assert np.abs(plan.q - q).max() < 1e-12
    assert np.abs(plan.qd - qd).max() < 1e-12 * max(1.0, np.abs(qd).max())
    assert not np.array_equal(plan.q[0], plan.q[1])  # it moved


def test_a_plan_through_a_singular_posture_is_an_error_naming_its_step():
    # the straight arm: J J^T has rank 1, no joint motion moves the endpoint along it
    with pytest.raises(ParameterError, match=r"lost rank at step 0 \(t = 0 s\)"):
        ik_desired(paper_arm(0.5), paper_task(), neutral=(0.0, 0.0, 0.0), nodes=8)


def test_the_plans_check_their_arrays_by_name():
    L = paper_arm(0.5).lengths
    R = np.zeros((10, 3, 2))
    kw = {"correction": 1.0, "pull": 1.0, "h": 0.01, "first_row": 0, "every": 1, "rows": 10}
    q0 = np.array(START_POSTURE)
    with pytest.raises(ParameterError, match=r"targets \[m\] must have shape"):
        inverse.resolved_rate_path(L, q0, q0, targets=R[:, :2], velocities=R, **kw)
    with pytest.raises(ParameterError, match=r"velocities \[m/s\] must have shape \(10, 3, 2\)"):
        inverse.resolved_rate_path(L, q0, q0, targets=R, velocities=R[:5], **kw)
    with pytest.raises(ParameterError, match="every must be >= 1"):
        inverse.resolved_rate_path(L, q0, q0, targets=R, velocities=R, **{**kw, "every": 0})
    with pytest.raises(ParameterError, match="need 11 steps, but targets has 10"):
        inverse.resolved_rate_path(L, q0, q0, targets=R, velocities=R, **{**kw, "rows": 11})
    with pytest.raises(ParameterError, match=r"q \[rad\] must have length 3"):
        inverse.resolved_rate_path(L, q0[:2], q0, targets=R, velocities=R, **kw)
    with pytest.raises(ParameterError, match=r"q_start \[rad\] must have length 3"):
        inverse.dls_path(L, np.zeros((4, 2)), (0.0, 1.0))
    with pytest.raises(ParameterError, match=r"lengths \[m\] must be > 0"):
        inverse.dls_path([0.3, 0.0, 0.1], np.zeros((4, 2)), q0)
    # integer angles are angles, not truncated: the plan moves them
    out = inverse.dls_path(L, np.array([[0.3, -0.4]]), [0, 1, 0])
    assert out.dtype == np.float64 and not np.array_equal(out[0], [0.0, 1.0, 0.0])


def test_the_compiled_first_guess_equals_the_numpy_formula():
    arm, task = paper_arm(0.5), paper_task()
    targets = task.target(np.arange(50) * task.period / 50)
    start = np.array(START_POSTURE, dtype=float)
    guess = ik_guess(arm, targets, start)
    q, out = start.copy(), np.empty((50, 3))
    damping, eye = 1e-6 * np.eye(2), np.eye(3)
    for k in range(50):
        for _ in range(100):
            p, J = kinematics.endpoint_and_jacobian(arm.lengths, q)
            e = targets[k] - p
            Jp = J.T @ np.linalg.inv(J @ J.T + damping)
            q = q + Jp @ e + 0.05 * (eye - Jp @ J) @ (start - q)
            if np.linalg.norm(e) < 1e-12:
                break
        out[k] = q
    assert np.abs(guess - out).max() < 1e-12
    # each node reaches its target, but for the last step's pull in the null space
    # (linear in the joints, so it moves the endpoint by the step's square: 1.5e-7 m here)
    reached = kinematics.endpoint(arm.lengths, guess)
    assert np.abs(reached - targets).max() < 1e-6
