"""Metrics on hand-made results with known answers."""

import math

import numpy as np
import pytest

from tacitarm.metrics import cycle_metrics, energy_per_cycle
from tacitarm.paper import paper_arm, paper_task
from tacitarm.result import SimulationResult

DT = 1e-3


def make_result(qd, tau_fb, tau_ff, q=None, err=None, period=2.0):
    N = qd.shape[0]
    n = qd.shape[1]
    target = np.zeros((N, 2))
    endpoint = np.zeros((N, 2))
    if err is not None:
        endpoint[:, 0] = err
    task = paper_task().__class__(frequency=1.0 / period)
    return SimulationResult(
        t=np.arange(N) * DT,
        q=np.zeros((N, n)) if q is None else q,
        qd=qd,
        endpoint=endpoint,
        target=target,
        tau_fb=tau_fb,
        tau_ff=tau_ff,
        final_q=np.zeros(n),
        final_qd=np.zeros(n),
        arm=paper_arm(),
        task=task,
        controller={},
        settings={"dt": DT},
    )


def test_energy_of_constant_power():
    N = 4500  # two whole 2 s cycles and a partial one, which is dropped
    qd = np.tile([2.0, -1.0, 0.0], (N, 1))
    fb = np.tile([0.5, 3.0, 7.0], (N, 1))
    ff = np.tile([-0.5, 1.0, 0.0], (N, 1))
    m = cycle_metrics(make_result(qd, fb, ff))
    assert len(m) == 2
    np.testing.assert_allclose(m.t_end, [2.0, 4.0])
    # applied torque (0, 4, 7): |power| = (0, 4, 0) W over 2 s
    np.testing.assert_allclose(m.energy, 2 * math.pi * 8.0, rtol=1e-12)
    np.testing.assert_allclose(m.energy_fb, 2 * math.pi * (1.0 + 3.0) * 2.0, rtol=1e-12)
    np.testing.assert_allclose(m.energy_ff, 2 * math.pi * (1.0 + 1.0) * 2.0, rtol=1e-12)
    np.testing.assert_allclose(m.share_fb, 1.0, rtol=1e-12)
    np.testing.assert_allclose(m.energy_joint[0], [0.0, 2 * math.pi * 8.0, 0.0], atol=1e-12)
    assert np.isnan(m.variability["energy"][0]) and m.variability["energy"][1] == 0.0


def test_energy_readings():
    N = 2000
    qd = np.tile([1.0, 1.0, 1.0], (N, 1))
    fb = np.zeros((N, 3))
    fb[:1000, 0] = 2.0
    fb[1000:, 0] = -1.0
    res = make_result(qd, fb, np.zeros((N, 3)))
    e = {
        r: energy_per_cycle(res, reading=r)[0, 0]
        for r in ("abs_work", "abs_work_no_2pi", "positive_work", "net_work", "torque_squared")
    }
    assert e["abs_work_no_2pi"] == pytest.approx(3.0)
    assert e["abs_work"] == pytest.approx(2 * math.pi * 3.0)
    assert e["positive_work"] == pytest.approx(2 * math.pi * 2.0)
    assert e["net_work"] == pytest.approx(2 * math.pi * 1.0)
    assert e["torque_squared"] == pytest.approx(4.0 + 1.0)


def test_rms_error_variability_and_correlation():
    N = 4000
    t = np.arange(N) * DT
    err = np.where(t < 2.0, 0.3, 0.1) * np.sign(np.sin(2 * np.pi * 5 * t) + 1e-12)
    q = np.zeros((N, 3))
    q[:, 0] = np.sin(np.pi * t)
    q[:, 1] = np.where(t < 2.0, 3 * np.sin(np.pi * t) + 1, -np.sin(np.pi * t))
    m = cycle_metrics(
        make_result(np.zeros((N, 3)), np.zeros((N, 3)), np.zeros((N, 3)), q=q, err=err)
    )
    np.testing.assert_allclose(m.error_rms, [0.3, 0.1], rtol=1e-12)
    assert m.variability["error_rms"][1] == pytest.approx(0.2)
    np.testing.assert_allclose(m.correlation, [1.0, -1.0], atol=1e-12)
    assert m.at(4.0) == 1
