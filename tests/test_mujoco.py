"""MuJoCo as a second engine: cross-validation against the native engine."""

import os
import sys

import numpy as np
import pytest

import tacitarm
from conftest import random_arm
from tacitarm import ParameterError, simulate
from tacitarm.paper import START_POSTURE, make_controller, paper_arm, paper_task

mujoco = pytest.importorskip("mujoco")

from tacitarm.engines.mujoco import MujocoEngine, mujoco_xml  # noqa: E402
from tacitarm.engines.native import NativeEngine  # noqa: E402


def passive(engine, q0, qd0, steps):
    engine.reset(q0, qd0)
    for _ in range(steps):
        engine.step(np.zeros(len(q0)))
    return engine.q, engine.qd


@pytest.mark.parametrize("seed", range(8))
def test_passive_random_arms_agree(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 6))
    arm = random_arm(rng, n)
    q0, qd0 = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)
    qa, _ = passive(NativeEngine(arm, 1e-3, "rk4"), q0, qd0, 1000)
    qb, _ = passive(MujocoEngine(arm, 1e-3, "rk4"), q0, qd0, 1000)
    # the same equations and the same RK4: only rounding differs
    np.testing.assert_allclose(qa, qb, rtol=0, atol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("integrator", ["semi_implicit_euler", "rk4"])
def test_paper_closed_loop_tacit_agrees_over_70s(integrator):
    arm, task = paper_arm(0.5), paper_task()
    a = simulate(
        arm, make_controller("tacit"), task, START_POSTURE, duration=70.0, integrator=integrator
    )
    b = simulate(
        arm,
        make_controller("tacit"),
        task,
        START_POSTURE,
        duration=70.0,
        integrator=integrator,
        engine="mujoco",
    )
    assert b.settings["engine"] == "mujoco" and b.settings["path"] == "compiled"
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-6)


@pytest.mark.slow
def test_table1_agrees_between_engines():
    from tacitarm.experiments.table1 import table1

    a, b = table1(), table1(engine="mujoco")
    for ra, rb in zip(a.rows, b.rows, strict=True):
        for key in ("error_rms_m", "energy_j", "energy_ff_j", "energy_fb_j"):
            if ra[key] is not None:
                assert rb[key] == pytest.approx(ra[key], rel=1e-3), (ra, key)


def test_user_controller_runs_on_mujoco():
    class Hold(tacitarm.Controller):
        def compute(self, obs):
            return tacitarm.ControlOutput(-0.5 * obs.qd, np.zeros(3))

    a = simulate(paper_arm(), Hold(), paper_task(), START_POSTURE, duration=0.5)
    b = simulate(paper_arm(), Hold(), paper_task(), START_POSTURE, duration=0.5, engine="mujoco")
    assert b.settings["path"] == "python"
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-10)


def test_generated_xml_round_trips(tmp_path):
    eng = MujocoEngine(paper_arm(0.5))
    path = eng.write_xml(tmp_path / "arm.xml")
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.nq == 3 and model.nu == 3
    assert model.opt.gravity[1] == pytest.approx(-9.81)
    # the load is merged into the hand: total mass is preserved
    assert model.body_mass.sum() == pytest.approx(paper_arm(0.5).total_mass)


def test_endpoint_from_mujoco_kinematics_matches_ours():
    eng = MujocoEngine(paper_arm())
    eng.reset(START_POSTURE, np.zeros(3))
    np.testing.assert_allclose(eng.endpoint(), [0.355, -0.282], atol=1e-12)


def test_zero_inertia_is_refused_with_reason():
    arm = paper_arm()
    seg = arm.segments[1].__class__(0.3, 1.0, 0.15, 0.0, "forearm")
    bad = tacitarm.ArmParams((arm.segments[0], seg, arm.segments[2]))
    with pytest.raises(ParameterError, match=r"inertia .* must be > 0 for MuJoCo"):
        mujoco_xml(bad)


def test_missing_mujoco_gives_install_hint(monkeypatch):
    from tacitarm.engines.mujoco.engine import import_mujoco

    monkeypatch.setitem(sys.modules, "mujoco", None)
    with pytest.raises(ParameterError, match=r"pip install 'tacitarm\[mujoco\]'"):
        import_mujoco()


def test_rendered_frame_to_png(tmp_path, monkeypatch):
    from tacitarm.engines.mujoco.png import write_png

    monkeypatch.setenv("MUJOCO_GL", os.environ.get("MUJOCO_GL", "egl"))
    eng = MujocoEngine(paper_arm())
    eng.reset(START_POSTURE, np.zeros(3))
    try:
        img = eng.render(160, 120)
    except RuntimeError as exc:
        pytest.skip(f"offscreen rendering is not available here: {exc}")
    assert img.shape == (120, 160, 3) and img.max() > img.min()
    path = write_png(img, tmp_path / "arm.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
