"""The Open Dynamics Engine as a third engine: cross-validation against the native engine.

ODE steps rigid bodies in maximal coordinates with a first-order
semi-implicit stepper; the native engine steps the joint coordinates. The two
are different discretisations of the same plant, so they agree to ``O(dt)``,
not to rounding: each is compared with a fine reference (native RK4 at
dt 1e-4, exact to ~1e-12 over 1 s) and must converge to it as dt shrinks.
"""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import tacitarm
from tacitarm import ParameterError, cycle_metrics, simulate
from tacitarm.engines.native import NativeEngine
from tacitarm.engines.ode import OdeEngine, _lib
from tacitarm.model.dynamics import mechanical_energy
from tacitarm.paper import START_POSTURE, make_controller, paper_arm, paper_task

try:
    _lib.load()
except ParameterError as _exc:  # pragma: no cover - depends on the machine
    pytest.skip(
        f"the ODE shared library is not installed (apt install libode8): {_exc}",
        allow_module_level=True,
    )

Q0 = np.array(START_POSTURE)
QD0 = np.array([0.5, -0.5, 1.0])


def passive(engine, q0, qd0, steps, energy_of=None):
    """Run without torque; return q, qd and the largest |E - E0| [J] along the way."""
    engine.reset(q0, qd0)
    zero = np.zeros(len(q0))
    worst = 0.0
    e0 = None if energy_of is None else mechanical_energy(energy_of, q0, qd0)
    for _ in range(steps):
        engine.step(zero)
        if e0 is not None:
            worst = max(worst, abs(mechanical_energy(energy_of, engine.q, engine.qd) - e0))
    return engine.q, engine.qd, worst


@pytest.fixture(scope="module")
def reference():
    """Native RK4 at dt 1e-4 over 1 s: energy drift ~1e-12 J, a stand-in for the exact motion."""
    q, qd, _ = passive(NativeEngine(paper_arm(), 1e-4, "rk4"), Q0, QD0, 10_000)
    return q, qd


def test_registered_with_costs():
    assert "ode" in tacitarm.engines.engine_names()
    entry = tacitarm.engines.ENGINES.get("ode")
    assert entry.factory is OdeEngine
    assert set(entry.meta["costs"]) == set(OdeEngine.integrators) == {"semi_implicit_euler"}


def test_reset_reads_back_the_state():
    eng = OdeEngine(paper_arm(0.5), 1e-3)
    q, qd = np.array([-2.5, 1.2, -0.4]), np.array([0.3, -1.1, 2.0])
    eng.reset(q, qd)
    np.testing.assert_allclose(eng.q, q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(eng.qd, qd, rtol=0, atol=1e-12)
    # the endpoint of ODE's bodies is tacitarm's forward kinematics
    arm = paper_arm(0.5)
    phi = np.cumsum(q)
    p = np.array([np.sum(arm.lengths * np.sin(phi)), -np.sum(arm.lengths * np.cos(phi))])
    np.testing.assert_allclose(eng.endpoint(), p, rtol=0, atol=1e-12)


def test_passive_motion_converges_to_the_reference(reference):
    """Max angle difference after 1 s and energy drift, ODE vs the fine native reference.

    Measured (paper arm, 0 kg, q0 = START_POSTURE, qd0 = (0.5, -0.5, 1) rad/s,
    E0 = -2.29 J): at dt 1e-3 ODE is 0.024 rad off (native semi-implicit Euler
    0.16 rad) and drifts at most 7.1e-3 J; at dt 1e-4 0.0025 rad (native
    0.016 rad) and 8.1e-4 J. The bands are 2x the measurement; the error must
    fall by at least 5x for 10x smaller dt (first order: 10x).
    """
    q_ref, _ = reference
    arm = paper_arm()
    errors = {}
    for dt, q_tol, e_tol in ((1e-3, 0.05, 0.015), (1e-4, 0.005, 0.0016)):
        q, _, drift = passive(OdeEngine(arm, dt), Q0, QD0, round(1.0 / dt), energy_of=arm)
        errors[dt] = np.abs(q - q_ref).max()
        assert errors[dt] < q_tol, (dt, errors[dt])
        assert drift < e_tol, (dt, drift)
        # the native engine's own first-order error at the same dt bounds ODE's
        qn, _, _ = passive(NativeEngine(arm, dt), Q0, QD0, round(1.0 / dt))
        assert errors[dt] < np.abs(qn - q_ref).max()
    assert errors[1e-4] < errors[1e-3] / 5


def test_load_and_damping_agree_with_native():
    """A 0.5 kg hand load with its own inertia and damped joints, over 0.5 s at dt 1e-4.

    Measured 5.0e-4 rad between ODE and native RK4 (the O(dt) difference of
    ODE's first-order step); the band allows 4x. The energy must fall by the
    same amount to 1 % (measured 0.8787 J native, 0.8788 J ODE).
    """
    base = paper_arm(0.5)
    arm = tacitarm.ArmParams(
        base.segments, load_mass=0.5, load_inertia=2e-4, damping=(0.05, 0.03, 0.01)
    )
    qa, qda, _ = passive(NativeEngine(arm, 1e-4, "rk4"), Q0, QD0, 5000)
    qb, qdb, _ = passive(OdeEngine(arm, 1e-4), Q0, QD0, 5000)
    np.testing.assert_allclose(qb, qa, rtol=0, atol=2e-3)
    e0 = mechanical_energy(arm, Q0, QD0)
    loss_a = e0 - mechanical_energy(arm, qa, qda)
    loss_b = e0 - mechanical_energy(arm, qb, qdb)
    assert loss_a > 0 and loss_b == pytest.approx(loss_a, rel=0.01)


def test_quick_stepper_runs_close_to_the_direct_one():
    arm = paper_arm()
    qa, _, _ = passive(OdeEngine(arm, 1e-3), Q0, QD0, 500)
    qb, _, _ = passive(OdeEngine(arm, 1e-3, stepper="quick", quick_iterations=50), Q0, QD0, 500)
    # iterative constraint solve (50 sweeps): loosely the same motion
    np.testing.assert_allclose(qb, qa, rtol=0, atol=0.05)


def test_angles_unwrap_through_full_turns():
    eng = OdeEngine(paper_arm(), 1e-3)
    _, _, _ = passive(eng, np.array([0.0, 0.0, 3.0]), np.array([0.0, 0.0, 40.0]), 300)
    # the hand spins several turns: q is continuous, beyond ODE's (-pi, pi]
    assert eng.q[2] > 2 * np.pi


def test_paper_pd_run_agrees_with_native():
    """The paper's PD controller at 0 kg over 4 s (two cycles of 2 s), dt 1e-3.

    Measured: cycle RMS error 0.11936 / 0.11052 m (ODE) against 0.11940 /
    0.11052 m (native), joint angles within 2.9e-3 rad, endpoint within
    3.5e-4 m. Bands: error to 0.2 %, energy per cycle to 1 %, angles 0.01 rad.
    """
    arm, task = paper_arm(), paper_task()
    a = simulate(arm, make_controller("pd"), task, START_POSTURE, duration=4.0)
    b = simulate(arm, make_controller("pd"), task, START_POSTURE, duration=4.0, engine="ode")
    assert b.settings["engine"] == "ode" and b.settings["path"] == "compiled"
    ma, mb = cycle_metrics(a), cycle_metrics(b)
    np.testing.assert_allclose(mb.error_rms, ma.error_rms, rtol=2e-3)
    np.testing.assert_allclose(mb.energy, ma.energy, rtol=1e-2)
    np.testing.assert_allclose(b.q, a.q, rtol=0, atol=1e-2)


def test_compiled_and_python_paths_agree(monkeypatch):
    """The compiled kernel calls the same ODE functions as :meth:`OdeEngine.step`."""
    arm, task = paper_arm(0.5), paper_task()
    a = simulate(arm, make_controller("tacit"), task, START_POSTURE, duration=2.0, engine="ode")
    monkeypatch.setattr(OdeEngine, "kernel", lambda self: None)
    b = simulate(arm, make_controller("tacit"), task, START_POSTURE, duration=2.0, engine="ode")
    assert (a.settings["path"], b.settings["path"]) == ("compiled", "python")
    # measured 3.6e-14 rad (the controllers' compiled and Python arithmetic round apart)
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-10)


@pytest.mark.slow  # compiles the batch loop once (about 50 s on 2 shared cores)
def test_batch_of_ode_runs_steps_each_world():
    specs = [
        tacitarm.RunSpec(engine="ode", controller="pd", duration_s=2.0, load_kg=m)
        for m in (0.0, 0.5)
    ]
    res = tacitarm.simulate_batch(specs, record="full").results
    alone = [simulate(s) for s in specs]
    for r, one in zip(res, alone, strict=True):
        np.testing.assert_array_equal(r.q, one.q)
    assert not np.allclose(res[0].q, res[1].q)


def test_runspec_runs_through_simulate():
    spec = tacitarm.RunSpec(engine="ode", controller="pd", duration_s=2.0)
    res = simulate(spec)
    assert res.settings["engine"] == "ode"
    assert np.all(np.isfinite(res.q)) and res.q.shape[1] == 3


def test_rk4_is_refused():
    with pytest.raises(ParameterError, match="integrator"):
        OdeEngine(paper_arm(), 1e-3, "rk4")


def test_armature_is_refused_by_name():
    arm = tacitarm.ArmParams(paper_arm().segments, armature=0.01)
    with pytest.raises(ParameterError, match="armature"):
        OdeEngine(arm)


def test_body_without_inertia_is_refused():
    arm = paper_arm()
    seg = arm.segments[1].__class__(0.3, 1.0, 0.15, 0.0, "forearm")
    bad = tacitarm.ArmParams((arm.segments[0], seg, arm.segments[2]))
    with pytest.raises(ParameterError, match=r"inertia \[kg m\^2\] > 0 for ODE"):
        OdeEngine(bad)


def test_missing_library_gives_install_hint(monkeypatch, tmp_path):
    monkeypatch.setattr(_lib, "_lib", None)
    monkeypatch.setenv(_lib.ENV_VAR, str(tmp_path / "no-libode.so"))
    with pytest.raises(ParameterError, match=r"apt install libode8") as info:
        OdeEngine(paper_arm())
    assert _lib.ENV_VAR in str(info.value)


def test_import_never_loads_ode_and_missing_library_is_one_error(tmp_path):
    code = textwrap.dedent(
        """
        import sys
        import tacitarm
        from tacitarm.paper import paper_arm
        maps = open("/proc/self/maps").read() if sys.platform.startswith("linux") else ""
        assert "libode" not in maps, "importing tacitarm loaded ODE"
        try:
            tacitarm.engines.engine_class("ode")(paper_arm())
        except tacitarm.ParameterError as exc:
            print("ERROR:", exc)
        """
    )
    env = dict(os.environ, TACITARM_ODE_LIBRARY=str(tmp_path / "missing" / "libode.so"))
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("ERROR: engine 'ode' needs the Open Dynamics Engine")
    assert "apt install libode8" in out.stdout
