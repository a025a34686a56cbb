"""The torque decomposition of Bastian et al. (1996): identity, convention, compensation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import tacitarm
from tacitarm.analysis.torques import (
    TorqueDecomposition,
    decompose_torques,
    interaction_compensation,
    last_cycle_rows,
)
from tacitarm.model import dynamics as D
from tacitarm.paper import setup as P

quiet = pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")


def _run(name="tacit", *, duration=1.0, **settings):
    return tacitarm.simulate(
        P.paper_arm(0.5),
        P.make_controller(name),
        P.paper_task(),
        P.START_POSTURE,
        duration=duration,
        **settings,
    )


@pytest.fixture(scope="module")
def tacit_run():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tacitarm.TacitarmWarning)
        return _run(duration=4.0)


@quiet
def test_identity_holds_with_armature():
    """The engine's inertia includes the joints' armature; so must the decomposition's.

    Semi-implicit Euler's velocity difference is the engine's acceleration, so a
    mass matrix without the armature (the old ``batch_mass_matrix``) leaves a
    residual of ``armature * qdd``, about 1e-3 N m here.
    """
    arm = dataclasses.replace(P.paper_arm(0.5), armature=(1e-3, 5e-4, 1e-4), load_inertia=2e-4)
    r = tacitarm.simulate(
        arm, P.make_controller("tacit"), P.paper_task(), P.START_POSTURE, duration=1.0
    )
    dec = decompose_torques(r, "difference")
    assert np.max(np.abs(dec.residual)) < 1e-9


@quiet
def test_identity_holds_with_damping():
    """The joints' viscous damping is a part of its own: ``-D qd``, in the identity.

    Without it the identity of a damped arm leaves ``D qd`` (about 1e-3 N m here).
    """
    arm = dataclasses.replace(P.paper_arm(0.5), damping=(0.01, 0.008, 0.002))
    r = tacitarm.simulate(
        arm, P.make_controller("tacit"), P.paper_task(), P.START_POSTURE, duration=1.0
    )
    dec = decompose_torques(r, "difference")
    assert np.max(np.abs(dec.residual)) < 1e-9
    np.testing.assert_array_equal(dec.damping, -(np.array([0.01, 0.008, 0.002]) * r.qd))
    assert np.max(np.abs(dec.damping)) > 1e-4
    assert "damping" in dec.parts("shoulder")


@quiet
@pytest.mark.parametrize("integrator", ["semi_implicit_euler", "rk4"])
@pytest.mark.parametrize("engine", ["native", "mujoco"])
def test_identity_within_1e9(engine, integrator):
    if engine == "mujoco":
        pytest.importorskip("mujoco")
    r = _run(engine=engine, integrator=integrator)
    dec = decompose_torques(r)
    assert dec.acceleration == ("difference" if integrator == "semi_implicit_euler" else "model")
    assert np.max(np.abs(dec.residual)) < 1e-9
    assert not np.any(dec.noise) and not np.any(dec.external)
    # the recorded parts are the run's own
    np.testing.assert_array_equal(dec.muscle, r.tau)
    np.testing.assert_array_equal(dec.muscle_ff, r.tau_ff)


@quiet
@pytest.mark.parametrize("engine", ["native", "mujoco"])
def test_difference_agrees_with_model_for_semi_implicit_euler(engine):
    """The velocity difference is the engine's acceleration: our model's, to rounding."""
    if engine == "mujoco":
        pytest.importorskip("mujoco")
    r = _run(engine=engine)
    a = decompose_torques(r, "difference").qdd
    b = decompose_torques(r, "model").qdd
    assert np.max(np.abs(a - b)) < 1e-7  # [rad/s^2]; torques agree to ~1e-13 N m


@quiet
def test_rk4_difference_is_the_average_acceleration():
    r = _run(integrator="rk4")
    diff = decompose_torques(r, "difference")
    assert np.max(np.abs(diff.residual)) > 1e-6  # O(dt): why "model" is the default for RK4


def test_convention_on_hand_made_state():
    """net = M_ii qdd_i, interaction = -(sum_{j!=i} M_ij qdd_j + h_i), gravity = -g_i."""
    arm = P.paper_arm(0.5)
    q = np.array([[0.3, 1.2, -0.4], [0.0, np.pi / 2, 0.0]])
    qd = np.array([[1.0, -2.0, 0.5], [0.0, 0.0, 0.0]])
    qdd = np.array([[3.0, -1.0, 2.0], [0.0, 0.0, 0.0]])
    tau = np.stack([D.inverse_dynamics(arm, q[k], qd[k], qdd[k]) for k in range(2)])
    r = _result(arm, q, qd, tau)
    dec = decompose_torques(r, "model")
    np.testing.assert_allclose(dec.qdd, qdd, atol=1e-10)
    for k in range(2):
        M = D.mass_matrix(arm, q[k])
        h = D.bias_torque(arm, q[k], qd[k])
        np.testing.assert_allclose(dec.net[k], np.diag(M) * qdd[k], atol=1e-10)
        inter = -(M @ qdd[k] - np.diag(M) * qdd[k]) - h
        np.testing.assert_allclose(dec.interaction[k], inter, atol=1e-10)
        np.testing.assert_allclose(dec.interaction_velocity[k], -h, atol=1e-14)
        np.testing.assert_allclose(dec.gravity[k], -D.gravity_torque(arm, q[k]), atol=1e-14)
    # at rest, holding against gravity: no net and no interaction torque
    np.testing.assert_allclose(dec.net[1], 0.0, atol=1e-12)
    np.testing.assert_allclose(dec.interaction[1], 0.0, atol=1e-12)
    np.testing.assert_allclose(dec.muscle[1], -dec.gravity[1], atol=1e-12)


def _result(arm, q, qd, tau):
    n_rows = q.shape[0]
    z = np.zeros((n_rows, 2))
    return tacitarm.SimulationResult(
        t=np.arange(n_rows) * 1e-3,
        q=q,
        qd=qd,
        endpoint=z,
        target=z.copy(),
        tau_fb=tau,
        tau_ff=np.zeros_like(tau),
        final_q=q[-1].copy(),
        final_qd=qd[-1].copy(),
        arm=arm,
        task=P.paper_task(),
        controller={},
        settings={"dt": 1e-3, "integrator": "semi_implicit_euler"},
    )


@quiet
def test_field_enters_as_external_torque():
    r = _run(field=tacitarm.VelocityField.curl(2.0))
    dec = decompose_torques(r)
    assert np.max(np.abs(dec.external)) > 1e-3
    assert np.max(np.abs(dec.residual)) < 1e-9


@quiet
def test_motor_noise_is_recovered_from_the_motion():
    r = _run(motor_noise=0.1, seed=3)
    dec = decompose_torques(r)
    assert np.max(np.abs(dec.noise)) > 1e-3
    assert np.max(np.abs(dec.residual)) < 1e-9
    with pytest.raises(tacitarm.ParameterError, match="motor_noise"):
        decompose_torques(r, "model")


@quiet
def test_strided_record_needs_model():
    r = _run(record="every:5")
    with pytest.raises(tacitarm.ParameterError, match="every 5 steps"):
        decompose_torques(r, "difference")
    dec = decompose_torques(r)
    assert dec.acceleration == "model" and np.max(np.abs(dec.residual)) < 1e-9
    with pytest.raises(tacitarm.ParameterError, match="acceleration"):
        decompose_torques(r, "finite")


def _hand_decomposition(ff, interaction):
    n_rows, n = interaction.shape
    z = np.zeros((n_rows, n))
    return TorqueDecomposition(
        t=np.arange(n_rows) * 1e-3,
        qdd=z,
        net=z,
        interaction_inertial=interaction,
        interaction_velocity=z.copy(),
        gravity=z.copy(),
        muscle_fb=z.copy(),
        muscle_ff=ff,
        external=z.copy(),
        noise=z.copy(),
        damping=z.copy(),
        acceleration="model",
        joint_names=("a", "b"),
        dt=1e-3,
    )


def test_compensation_on_hand_made_signals():
    t = np.linspace(0.0, 2.0, 400, endpoint=False)
    inter = np.stack([np.sin(np.pi * t), 0.5 * np.cos(2 * np.pi * t)], axis=1)
    full = interaction_compensation(_hand_decomposition(-inter + 0.7, inter))
    np.testing.assert_allclose(full.correlation, 1.0, atol=1e-12)
    np.testing.assert_allclose(full.slope, 1.0, atol=1e-12)
    np.testing.assert_allclose(full.cancelled, 1.0, atol=1e-12)
    np.testing.assert_allclose(full.signal_mean, 0.7, atol=1e-12)
    half = interaction_compensation(_hand_decomposition(-0.5 * inter, inter))
    np.testing.assert_allclose(half.slope, 0.5, atol=1e-12)
    np.testing.assert_allclose(half.cancelled, 0.75, atol=1e-12)  # 1 - 0.5^2
    none = interaction_compensation(_hand_decomposition(np.zeros_like(inter), inter))
    assert np.all(np.isnan(none.correlation))
    np.testing.assert_array_equal(none.slope, 0.0)
    np.testing.assert_array_equal(none.cancelled, 0.0)
    d = none.to_dict()
    assert d["correlation"] == {"a": None, "b": None} and d["slope"]["b"] == 0.0


def test_compensation_of_a_run(tacit_run):
    a, b = last_cycle_rows(tacit_run)
    assert (a, b) == (2000, 4000)
    c = interaction_compensation(tacit_run, "muscle")
    assert c.t_start == pytest.approx(2.0) and c.t_stop == pytest.approx(4.0)
    assert np.all(np.isfinite(c.correlation)) and np.all(c.interaction_rms > 0)
    with pytest.raises(tacitarm.ParameterError, match="signal"):
        interaction_compensation(tacit_run, "everything")


def test_rows_and_joint_checks(tacit_run):
    dec = decompose_torques(tacit_run)
    part = dec.rows(10, 20)
    assert len(part) == 10 and part.t[0] == tacit_run.t[10]
    with pytest.raises(tacitarm.ParameterError, match="rows"):
        dec.rows(20, 10)
    assert dec.joint("elbow") == 1 and dec.joint(-1) == 2
    with pytest.raises(tacitarm.ParameterError, match="joint"):
        dec.joint("knee")
    assert set(dec.parts("shoulder")) == {"net", "interaction", "gravity", "muscle"}
    with pytest.raises(ValueError):
        dec.net[0, 0] = 1.0  # read-only


@quiet
def test_pd_has_no_feedforward_to_compensate():
    r = _run("pd", duration=2.0)
    ff = interaction_compensation(r, "ff")
    np.testing.assert_array_equal(ff.slope, 0.0)
    mus = interaction_compensation(r, "muscle")
    fb = interaction_compensation(r, "fb")
    np.testing.assert_array_equal(mus.correlation, fb.correlation)


def test_last_cycle_needs_a_cycle(tacit_run):
    short = dataclasses.replace(
        tacit_run,
        t=tacit_run.t[:100],
        q=tacit_run.q[:100],
        qd=tacit_run.qd[:100],
        endpoint=tacit_run.endpoint[:100],
        target=tacit_run.target[:100],
        tau_fb=tacit_run.tau_fb[:100],
        tau_ff=tacit_run.tau_ff[:100],
    )
    with pytest.raises(tacitarm.ParameterError, match="whole cycle"):
        last_cycle_rows(short)
