"""Invariants of the integrators: energy conservation and order of convergence."""

import numpy as np
import pytest

from conftest import random_arm
from tacitarm.engines.native import NativeEngine
from tacitarm.model import lumped, mechanical_energy
from tacitarm.paper import paper_arm


def run_passive(arm, q0, qd0, dt, steps, integrator):
    eng = NativeEngine(arm, dt, integrator)
    eng.reset(q0, qd0)
    zero = np.zeros(arm.n_joints)
    traj = []
    for _ in range(steps):
        eng.step(zero)
        traj.append((eng.q, eng.qd))
    return traj


# A moderate passive swing of the paper's arm with the hand load, released from
# rest. (Whip-like starts of this chaotic triple pendulum drive the light hand
# past 80 rad/s, where 1 ms is too coarse for any fixed-step method.)
Q0 = np.array([0.5, 0.5, 0.3])


def max_energy_error(arm, dt, integrator, T=10.0):
    E0 = mechanical_energy(arm, Q0, np.zeros(3))
    traj = run_passive(arm, Q0, np.zeros(3), dt, round(T / dt), integrator)
    rest = -arm.gravity * lumped(arm).G.sum()  # energy of the arm hanging still
    # relative to the energy above rest, the energy that can be exchanged
    return max(abs(mechanical_energy(arm, q, qd) - E0) for q, qd in traj) / (E0 - rest)


def test_rk4_conserves_energy_of_passive_arm():
    assert max_energy_error(paper_arm(0.5), 1e-3, "rk4") < 1e-6


def test_semi_implicit_euler_energy_error_is_first_order():
    # The velocity-form semi-implicit Euler (as in ODE and MuJoCo) is not
    # symplectic for a posture-dependent mass matrix: its energy error is O(dt).
    arm = paper_arm(0.5)
    e1 = max_energy_error(arm, 1e-3, "semi_implicit_euler", T=2.0)
    e2 = max_energy_error(arm, 5e-4, "semi_implicit_euler", T=2.0)
    assert e1 < 0.1
    assert 1.6 < e1 / e2 < 2.4


@pytest.mark.parametrize(("integrator", "order"), [("semi_implicit_euler", 1), ("rk4", 4)])
def test_order_of_convergence(integrator, order):
    arm = random_arm(np.random.default_rng(7), 3)
    q0, qd0 = np.array([0.5, 0.8, -0.3]), np.array([0.5, -0.5, 1.0])
    T = 0.5
    ref = run_passive(arm, q0, qd0, 1e-4, 5000, "rk4")[-1][0]
    dts = [2e-2, 1e-2, 5e-3] if order == 4 else [4e-3, 2e-3, 1e-3]
    errs = [
        np.linalg.norm(run_passive(arm, q0, qd0, dt, round(T / dt), integrator)[-1][0] - ref)
        for dt in dts
    ]
    slopes = np.diff(np.log(errs)) / np.diff(np.log(dts))
    assert np.all(np.abs(slopes - order) < 0.35), (errs, slopes)
