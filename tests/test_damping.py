"""Joint damping, armature and the load's own inertia: our engine against MuJoCo and the model."""

import numpy as np
import pytest

from tacitarm import ArmParams, simulate
from tacitarm.engines.native import NativeEngine
from tacitarm.model import forward_dynamics, inverse_dynamics, mass_matrix
from tacitarm.paper import START_POSTURE, make_controller, paper_arm, paper_task

pytestmark = pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")


def extended(load=0.5):
    base = paper_arm(load)
    return ArmParams(
        base.segments,
        load_mass=base.load_mass,
        joint_names=base.joint_names,
        damping=(0.02, 0.01, 0.005),
        armature=(1e-3, 5e-4, 1e-4),
        load_inertia=2e-4,
    )


def test_armature_adds_to_the_mass_matrix_diagonal_and_load_inertia_to_the_hand():
    a, b = extended(), paper_arm(0.5)
    q = np.array([0.3, 1.1, -0.4])
    diff = mass_matrix(a, q) - mass_matrix(b, q)
    expected = np.diag([1e-3, 5e-4, 1e-4]) + 2e-4 * np.ones((3, 3))  # the hand turns with all
    np.testing.assert_allclose(diff, expected, atol=1e-15)


def test_compiled_step_matches_the_model_with_damping_and_armature():
    arm = extended()
    q, qd, tau = np.array([0.2, 1.3, 0.1]), np.array([0.5, -1.0, 2.0]), np.array([0.3, 0.1, 0.0])
    eng = NativeEngine(arm, 1e-6, "semi_implicit_euler")
    eng.reset(q, qd)
    eng.step(tau)
    qdd = (eng.qd - qd) / 1e-6
    np.testing.assert_allclose(qdd, forward_dynamics(arm, q, qd, tau), rtol=1e-9)
    np.testing.assert_allclose(inverse_dynamics(arm, q, qd, qdd), tau, atol=1e-9)


def test_damping_dissipates_the_passive_arm():
    from tacitarm.model import mechanical_energy

    arm = ArmParams(paper_arm(0.0).segments, damping=0.01)
    eng = NativeEngine(arm, 1e-3, "rk4")
    eng.reset([1.0, 0.5, 0.0], [0.0, 0.0, 0.0])
    energies = []
    for _ in range(2000):
        eng.step(np.zeros(3))
        energies.append(mechanical_energy(arm, eng.q, eng.qd))
    assert energies[-1] < energies[0] - 1e-3


@pytest.mark.parametrize(
    "integrator", ["semi_implicit_euler", pytest.param("rk4", marks=pytest.mark.slow)]
)
def test_native_and_mujoco_agree_with_damping_armature_and_load_inertia(integrator):
    pytest.importorskip("mujoco")
    arm, task = extended(), paper_task()
    kw = {"duration": 2.0, "integrator": integrator}
    a = simulate(arm, make_controller("tacit"), task, START_POSTURE, **kw)
    b = simulate(arm, make_controller("tacit"), task, START_POSTURE, engine="mujoco", **kw)
    # MuJoCo's Euler integrates joint damping implicitly (ours explicitly): O(dt b / I) apart
    tol = 1e-9 if integrator == "rk4" else 5e-3
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=tol)


def test_round_trip_and_validation():
    from tacitarm import ParameterError

    arm = extended()
    assert ArmParams.from_dict(arm.to_dict()) == arm
    with pytest.raises(ParameterError, match=r"damping \[N m s/rad\]"):
        ArmParams(arm.segments, damping=-1.0)
    with pytest.raises(ParameterError, match=r"armature \[kg m\^2\]"):
        ArmParams(arm.segments, armature=(1.0, 2.0))
    assert arm.scaled(0.5).armature == (5e-4, 2.5e-4, 5e-5)
