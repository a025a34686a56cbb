"""Analytic checks of the engine's dynamics."""

import dataclasses

import numpy as np
import pytest

from conftest import random_arm
from tacitarm.arm.kinematics import trig_kernel
from tacitarm.arm.model import ArmParams, Segment
from tacitarm.engines.native import _kernels
from tacitarm.model import (
    forward_dynamics,
    gravity_torque,
    lumped,
    mass_matrix,
)


def spong_two_link(arm, q, qd):
    """Textbook closed form (Spong, Hutchinson & Vidyasagar, sec. 7.4), angles from +x.

    Our theta1 is measured from the downward vertical, so Spong's q1 = theta1 - pi/2.
    """
    (s1, s2) = arm.segments
    m1, m2, l1, lc1, lc2, I1, I2 = (
        s1.mass,
        s2.mass,
        s1.length,
        s1.com,
        s2.com,
        s1.inertia,
        s2.inertia,
    )
    g = arm.gravity
    q1, q2 = q[0] - np.pi / 2, q[1]
    d11 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * np.cos(q2)) + I1 + I2
    d12 = m2 * (lc2**2 + l1 * lc2 * np.cos(q2)) + I2
    d22 = m2 * lc2**2 + I2
    M = np.array([[d11, d12], [d12, d22]])
    h = -m2 * l1 * lc2 * np.sin(q2)
    c = np.array([2 * h * qd[0] * qd[1] + h * qd[1] ** 2, -h * qd[0] ** 2])
    gv = np.array(
        [
            (m1 * lc1 + m2 * l1) * g * np.cos(q1) + m2 * lc2 * g * np.cos(q1 + q2),
            m2 * lc2 * g * np.cos(q1 + q2),
        ]
    )
    return M, c, gv


def kernel_accel(arm, q, qd, tau):
    lp = lumped(arm)
    n = arm.n_joints
    s, c = np.empty(n), np.empty(n)
    trig_kernel(n, np.asarray(q, float), s, c)
    out = np.empty(n)
    _kernels.accel_kernel(
        n,
        np.ascontiguousarray(lp.H),
        lp.G,
        lp.inertia,
        lp.gravity,
        np.ascontiguousarray(lp.armature),
        lp.damping,
        s,
        c,
        np.asarray(qd, float),
        np.asarray(tau, float),
        np.empty((n + 3, n)),
        out,
    )
    return out


def test_two_link_against_closed_form(rng):
    arm = random_arm(rng, 2, load=False)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, 2)
        qd = rng.uniform(-5, 5, 2)
        tau = rng.uniform(-3, 3, 2)
        M, c, g = spong_two_link(arm, q, qd)
        np.testing.assert_allclose(mass_matrix(arm, q), M, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(gravity_torque(arm, q), g, rtol=1e-12, atol=1e-13)
        expected = np.linalg.solve(M, tau - c - g)
        # both are double-precision solves of a 2x2 system with condition < 1e3
        np.testing.assert_allclose(kernel_accel(arm, q, qd, tau), expected, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(
            forward_dynamics(arm, q, qd, tau), expected, rtol=1e-10, atol=1e-10
        )


@pytest.mark.parametrize("n", [2, 3, 4, 6])
def test_kernel_matches_numpy_model(rng, n):
    arm = random_arm(rng, n)
    for _ in range(5):
        q, qd, tau = rng.uniform(-3, 3, n), rng.uniform(-4, 4, n), rng.uniform(-2, 2, n)
        M = mass_matrix(arm, q)
        np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-15)
        assert np.all(np.linalg.eigvalsh(M) > 0)
        np.testing.assert_allclose(
            kernel_accel(arm, q, qd, tau), forward_dynamics(arm, q, qd, tau), rtol=1e-9, atol=1e-9
        )


def test_point_load_equals_merged_distal_body(rng):
    """A point load at the tip is the same plant as a heavier last segment."""
    arm = random_arm(rng, 3, load=False).with_load(0.4)
    last = arm.segments[-1]
    m = last.mass + arm.load_mass
    com = (last.mass * last.com + arm.load_mass * last.length) / m
    inertia = (
        last.inertia + last.mass * (last.com - com) ** 2 + arm.load_mass * (last.length - com) ** 2
    )
    merged = ArmParams((*arm.segments[:-1], Segment(last.length, m, com, inertia)))
    q, qd, tau = rng.uniform(-2, 2, 3), rng.uniform(-3, 3, 3), rng.uniform(-1, 1, 3)
    np.testing.assert_allclose(
        kernel_accel(arm, q, qd, tau), kernel_accel(merged, q, qd, tau), rtol=1e-10, atol=1e-12
    )


def test_hanging_arm_is_at_rest():
    arm = random_arm(np.random.default_rng(3), 3)
    np.testing.assert_allclose(
        kernel_accel(arm, np.zeros(3), np.zeros(3), np.zeros(3)), 0.0, atol=1e-15
    )


def test_gravity_torque_is_gradient_of_potential(rng):
    from tacitarm.model import mechanical_energy

    arm = random_arm(rng, 4)
    q = rng.uniform(-2, 2, 4)
    h = 1e-6
    grad = [
        (
            mechanical_energy(arm, q + h * e, np.zeros(4))
            - mechanical_energy(arm, q - h * e, np.zeros(4))
        )
        / (2 * h)
        for e in np.eye(4)
    ]
    np.testing.assert_allclose(gravity_torque(arm, q), grad, rtol=1e-7, atol=1e-8)


def test_scaled_arm_scales_everything_but_lengths():
    from tacitarm.paper import paper_arm

    full = paper_arm(0.5, mass_scale=1.0)
    scaled = paper_arm(0.5)
    np.testing.assert_allclose(scaled.masses, 0.3 * full.masses)
    np.testing.assert_allclose(scaled.inertias, 0.3 * full.inertias)
    np.testing.assert_allclose(scaled.lengths, full.lengths)
    assert scaled.load_mass == pytest.approx(0.15)
    assert dataclasses.replace(scaled) == scaled
