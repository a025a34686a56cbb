"""Principal components of joint angles and torques per cycle, on signals with known answers."""

from __future__ import annotations

import numpy as np
import pytest

import tacitarm
from tacitarm.metrics.synergy import SynergyMetrics, principal_components, synergy_metrics
from tacitarm.paper import setup as P

T = np.linspace(0.0, 1.0, 400, endpoint=False)  # one whole period


def test_perfectly_correlated_joints_have_one_component():
    x = np.stack([np.sin(2 * np.pi * T), 2.0 * np.sin(2 * np.pi * T) + 5.0], axis=1)
    pc = principal_components(x)
    np.testing.assert_allclose(pc.explained, [1.0], atol=1e-12)
    np.testing.assert_allclose(pc.loadings[0], np.array([1.0, 2.0]) / np.sqrt(5.0), atol=1e-12)
    np.testing.assert_allclose(pc.variance, [0.5 * 5.0], rtol=1e-12)  # (1 + 4) / 2


def test_uncorrelated_equal_signals_split_evenly():
    x = np.stack([np.sin(2 * np.pi * T), np.cos(2 * np.pi * T)], axis=1)
    np.testing.assert_allclose(principal_components(x).explained, [0.5], atol=1e-12)
    three = np.stack([np.sin(2 * np.pi * T), np.cos(2 * np.pi * T), np.sin(4 * np.pi * T)], axis=1)
    np.testing.assert_allclose(principal_components(three).explained, [1 / 3], atol=1e-12)


def test_dominant_signal_and_sign_convention():
    x = np.stack([3.0 * np.sin(2 * np.pi * T), np.cos(2 * np.pi * T)], axis=1)
    pc = principal_components(x)
    np.testing.assert_allclose(pc.explained, [9.0 / 10.0], atol=1e-12)
    np.testing.assert_allclose(np.abs(pc.loadings[0]), [1.0, 0.0], atol=1e-12)
    anti = np.stack([np.sin(2 * np.pi * T), -np.sin(2 * np.pi * T)], axis=1)
    # largest-magnitude entry positive; on a tie the first
    np.testing.assert_allclose(
        principal_components(anti).loadings[0], [1 / np.sqrt(2), -1 / np.sqrt(2)], atol=1e-12
    )
    np.testing.assert_allclose(
        principal_components(-anti).loadings[0], [1 / np.sqrt(2), -1 / np.sqrt(2)], atol=1e-12
    )


def test_standardised_two_signals_give_half_one_plus_abs_r(rng):
    a = rng.normal(size=1000)
    b = -0.6 * a + 0.8 * rng.normal(size=1000)
    r = np.corrcoef(a, b)[0, 1]
    pc = principal_components(np.stack([10.0 * a, b], axis=1), standardise=True)
    np.testing.assert_allclose(pc.explained, [(1 + abs(r)) / 2], atol=1e-12)


def test_constant_segment_gives_nan():
    x = np.ones((50, 2))
    pc = principal_components(x)
    assert np.isnan(pc.explained[0]) and np.all(np.isnan(pc.loadings[0]))
    half = np.stack([np.sin(2 * np.pi * T), np.zeros_like(T)], axis=1)
    assert principal_components(half).explained[0] == pytest.approx(1.0)
    assert np.isnan(principal_components(half, standardise=True).explained[0])


def test_batch_equals_one_by_one(rng):
    x = rng.normal(size=(4, 30, 3)) * np.array([1.0, 2.0, 0.5])
    batch = principal_components(x)
    for k in range(4):
        one = principal_components(x[k])
        np.testing.assert_allclose(batch.explained[k], one.explained[0], atol=1e-12)
        np.testing.assert_allclose(batch.loadings[k], one.loadings[0], atol=1e-12)


def test_bad_input():
    with pytest.raises(tacitarm.ParameterError, match="shape"):
        principal_components(np.zeros(5))
    with pytest.raises(tacitarm.ParameterError, match="finite"):
        principal_components(np.full((3, 2), np.nan))


@pytest.fixture(scope="module")
def run():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tacitarm.TacitarmWarning)
        return tacitarm.simulate(
            P.paper_arm(0.5),
            P.make_controller("tacit"),
            P.paper_task(),
            P.START_POSTURE,
            duration=7.0,
        )


def test_synergy_metrics_of_a_run(run):
    s = synergy_metrics(run)
    m = tacitarm.cycle_metrics(run)
    assert isinstance(s, SynergyMetrics) and len(s) == 3  # the partial fourth cycle is left out
    np.testing.assert_allclose(s.t_end, m.t_end)
    assert s.angle_loadings.shape == (3, 3) and s.torque_loadings.shape == (3, 3)
    np.testing.assert_allclose(np.linalg.norm(s.angle_loadings, axis=1), 1.0)
    assert np.all((s.angle_explained > 1 / 3) & (s.angle_explained <= 1.0))
    assert s.joint_names == ("shoulder", "elbow", "wrist")
    # the paper's correlation is the two-joint, standardised case
    se = synergy_metrics(run, joints=("shoulder", "elbow"), standardise=True)
    np.testing.assert_allclose(se.angle_explained, (1 + np.abs(m.correlation)) / 2, atol=1e-9)
    ff = synergy_metrics(run, torque="feedforward", joints=(0, 1))
    assert ff.torque == "feedforward" and ff.joints == (0, 1)
    d = s.to_dict()
    assert len(d["angle_explained"]) == 3 and d["joints"] == ["shoulder", "elbow", "wrist"]


def test_synergy_metrics_errors(run):
    with pytest.raises(tacitarm.ParameterError, match="torque"):
        synergy_metrics(run, torque="fb")
    with pytest.raises(tacitarm.ParameterError, match="joint"):
        synergy_metrics(run, joints=("shoulder", "knee"))
    with pytest.raises(tacitarm.ParameterError, match="distinct"):
        synergy_metrics(run, joints=(0, 0))
    with pytest.raises(tacitarm.ParameterError, match="SimulationResult"):
        synergy_metrics("run")
