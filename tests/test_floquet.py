"""Floquet multipliers: the machinery against known answers, and the paper's orbit."""

import dataclasses

import numpy as np
import pytest

from tacitarm import LineTask, ParameterError
from tacitarm.analysis.floquet import (
    LoopSystem,
    arm_floquet,
    floquet_batch,
    monodromy,
    multipliers_of,
    return_map,
)
from tacitarm.arm import kinematics
from tacitarm.model import mass_matrix
from tacitarm.paper import START_POSTURE, paper_arm, paper_gains, paper_task


def _expm(A, T, steps=4096):
    """exp(A T) by scaling and squaring of a Taylor series (no scipy needed)."""
    M = A * (T / steps)
    E = np.eye(A.shape[0])
    term = np.eye(A.shape[0])
    for k in range(1, 12):
        term = term @ M / k
        E = E + term
    return np.linalg.matrix_power(E, steps)


def test_monodromy_of_a_damped_linear_system_is_its_flow_map():
    # x'' + 2 z w x' + w^2 x = 0 and a decoupled decay: the period map is exp(A T)
    w, z, T = 3.0, 0.1, 2.0
    A = np.array([[0.0, 1.0, 0.0], [-(w**2), -2 * z * w, 0.0], [0.0, 0.0, -0.5]])
    Phi = _expm(A, T)
    x_star = np.zeros(3)

    def fmap(which, states):
        return states @ Phi.T

    _px, (jac,) = monodromy(fmap, x_star[None], 1e-6)
    np.testing.assert_allclose(jac[0], Phi, atol=1e-9)
    mu = multipliers_of(jac[0])
    lam = np.linalg.eigvals(A)
    expected = np.exp(lam * T)
    np.testing.assert_allclose(np.sort(np.abs(mu)), np.sort(np.abs(expected)), rtol=1e-7)
    res = floquet_batch([None], np.array([[0.3, -0.2, 1.0]]), fmap=fmap)[0]
    assert res.closed and res.closure < 1e-9  # linear: one Newton step finds x* = 0
    np.testing.assert_allclose(res.spectral_radius, np.exp(-z * w * T), rtol=1e-7)


def _still_target_system(learning):
    """Gravity-free paper arm, its target (to 1e-9 m) at the neutral posture's endpoint."""
    arm = dataclasses.replace(paper_arm(0.5), gravity=0.0)
    p = kinematics.endpoint(arm.lengths, np.array(START_POSTURE))
    eps = np.array([1e-9, 0.0])
    task = LineTask(p1=tuple(p + eps), p2=tuple(p - eps), frequency=0.5)
    return arm, LoopSystem(arm, paper_gains(), task, learning=learning)


def _exact_discrete_multipliers(arm, gains, learning, dt=1e-3, steps=2000):
    """The step map of the loop linearised at rest at the neutral posture, to the period's power.

    One step (the loop's order): fb = -K x - B v, ff = C I, I' = I + dt fb,
    v' = v + dt M^-1 (fb + ff), x' = x + dt v' (semi-implicit Euler), with
    K = k J^T J + A at the neutral posture (p = r there, gravity off).
    """
    q0 = np.array(START_POSTURE)
    n = 3
    J = kinematics.jacobian(arm.lengths, q0)
    K = gains.k * J.T @ J + np.diag(gains.A)
    B = np.diag(gains.B)
    C = np.diag(gains.C) if learning else np.zeros((n, n))
    Minv = np.linalg.inv(mass_matrix(arm, q0))
    Z, Id = np.zeros((n, n)), np.eye(n)
    # fb and ff as rows acting on (x, v, I)
    FB = np.hstack([-K, -B, Z])
    FF = np.hstack([Z, Z, C])
    I_new = np.hstack([Z, Z, Id]) + dt * FB
    v_new = np.hstack([Z, Id, Z]) + dt * Minv @ (FB + FF)
    x_new = np.hstack([Id, Z, Z]) + dt * v_new
    S = np.vstack([x_new, v_new, I_new])
    if not learning:
        S = S[: 2 * n, : 2 * n]
    return multipliers_of(np.linalg.matrix_power(S, steps))


@pytest.mark.parametrize("learning", [False, True])
def test_multipliers_of_the_arm_at_rest_match_the_linearised_step_map(learning):
    arm, sysm = _still_target_system(learning)
    x0 = np.zeros((1, sysm.n_state))
    x0[0, :3] = START_POSTURE
    x0[0, 3] = 0.01  # start off the orbit: Newton must find it
    res = floquet_batch([sysm], x0)[0]
    assert res.closed, res.summary()
    np.testing.assert_allclose(res.state[:3], START_POSTURE, atol=1e-7)
    expected = _exact_discrete_multipliers(arm, sysm.gains, learning)
    big = np.abs(expected) > 1e-6  # the fastest modes decay to ~0 in a period
    np.testing.assert_allclose(
        np.sort(np.abs(res.multipliers))[::-1][big], np.abs(expected)[big], rtol=1e-4
    )
    assert res.spectral_radius < 1.0
    assert res.h_agreement < 1e-4
    if learning:
        # the learned integral adds slow modes: the radius exceeds feedback's alone
        assert 0.5 < res.spectral_radius < 1.0


def test_paper_05kg_orbit_closes_and_is_stable():
    res = arm_floquet(paper_arm(0.5), paper_gains(), paper_task(), warmup=70.0)
    assert res.closed, res.summary()
    assert res.closure < 1e-9
    assert res.closure_warmup < 1e-2  # the simulated 70 s run nearly repeats already
    assert 0.8 < res.spectral_radius < 0.99  # measured: 0.9146
    assert abs(res.radius_check - res.spectral_radius) < 1e-4
    assert res.h_agreement < 1e-4
    # periodic integral: the feedback averages to zero over the orbit's cycle
    assert len(res.labels) == 9 and res.labels[6].startswith("I_")


def test_return_map_is_the_stroboscopic_map_of_a_continuous_run():
    sysm = LoopSystem(paper_arm(0.5), paper_gains(), paper_task())
    x = np.zeros((1, 9))
    x[0, :3] = START_POSTURE
    two = return_map([sysm], [0], x, periods=2)
    once = return_map([sysm], [0], return_map([sysm], [0], x))
    np.testing.assert_allclose(two, once, rtol=0, atol=1e-9)


def test_return_map_rejects_wrong_state_sizes():
    sysm = LoopSystem(paper_arm(0.5), paper_gains(), paper_task())
    with pytest.raises(ParameterError, match="9 components"):
        return_map([sysm], [0], np.zeros((1, 6)))
