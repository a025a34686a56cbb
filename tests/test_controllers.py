"""The controller contract and the wall between controllers and dynamics."""

import ast
import math
from pathlib import Path

import numpy as np
import pytest

import tacitarm
from tacitarm import Controller, ControlOutput, FeedbackController, TaskSpaceGains, simulate
from tacitarm.experiments.presets import START_POSTURE, make_controller, paper_arm, paper_task

CONTROLLERS = Path(tacitarm.__file__).parent / "controllers"
ALLOWED = {
    "numpy",
    "numba",
    "math",
    "abc",
    "dataclasses",
    "typing",
    "collections",
    "__future__",
    "tacitarm._validation",
    "tacitarm.kernel",
    "tacitarm.controllers",
}


def imported_modules(path: Path) -> set[str]:
    mods = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            mods |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            mods |= {f"{node.module}.{a.name}" for a in node.names}
    return mods


@pytest.mark.parametrize("path", sorted(CONTROLLERS.glob("*.py")), ids=lambda p: p.name)
def test_controllers_cannot_import_the_dynamics(path):
    for mod in imported_modules(path):
        assert any(mod == a or mod.startswith(a + ".") for a in ALLOWED), (path.name, mod)


def test_observation_carries_no_model():
    fields = set(tacitarm.Observation.__dataclass_fields__)
    assert fields == {"t", "q", "qd", "endpoint", "target", "jacobian", "dt", "target_velocity",
                      "target_acceleration"}  # fmt: skip


@pytest.mark.parametrize("name", ["pd", "tacit", "high_gain_pd"])
def test_compiled_path_equals_python_path(name):
    arm, task = paper_arm(0.5), paper_task()
    kw = {"duration": 2.0, "dt": 1e-3}
    fast = simulate(arm, make_controller(name), task, START_POSTURE, compiled=True, **kw)
    slow = simulate(arm, make_controller(name), task, START_POSTURE, compiled=False, **kw)
    assert fast.settings["path"] == "compiled" and slow.settings["path"] == "python"
    # same law, same floating-point operations up to summation order: agreement
    # to ~1e-12 after 2000 closed-loop steps
    np.testing.assert_allclose(fast.q, slow.q, rtol=0, atol=1e-10)
    np.testing.assert_allclose(fast.tau_ff, slow.tau_ff, rtol=0, atol=1e-10)
    np.testing.assert_allclose(fast.tau_fb, slow.tau_fb, rtol=0, atol=1e-10)


class ConstantTorque(Controller):
    """A user controller written in plain Python."""

    def __init__(self, tau):
        self.tau = np.asarray(tau, float)
        self.calls_ = 0

    def reset(self):
        self.calls_ = 0

    def compute(self, obs):
        self.calls_ += 1
        return ControlOutput(np.zeros_like(self.tau), self.tau)


def test_user_controller_runs_and_is_reset():
    arm = paper_arm()
    ctrl = ConstantTorque([0.0, 0.0, 0.0])
    res = simulate(arm, ctrl, paper_task(), [0.0, 0.0, 0.0], duration=0.1)
    assert ctrl.calls_ == 100
    # hanging still with no torque: stays still
    np.testing.assert_allclose(res.q, 0.0, atol=1e-15)
    assert res.controller["kind"] == "python"
    simulate(arm, ctrl, paper_task(), [0.0, 0.0, 0.0], duration=0.05)
    assert ctrl.calls_ == 50


def test_tacit_feedforward_is_C_times_feedback_integral():
    res = simulate(
        paper_arm(), make_controller("tacit"), paper_task(), START_POSTURE, duration=4.0
    )
    np.testing.assert_allclose(res.tau_ff, 0.15 * res.feedback_integral(), rtol=1e-12, atol=1e-14)
    assert np.all(res.tau_ff[0] == 0.0)


def test_feedback_law_by_hand():
    g = TaskSpaceGains(neutral=(0.0, 1.0), k=10.0, A=(0.5, 0.0), B=(0.1, 0.2))
    ctrl = FeedbackController(g)
    J = np.array([[1.0, 2.0], [3.0, 4.0]])
    obs = tacitarm.Observation(
        0.0,
        np.array([0.2, 1.5]),
        np.array([1.0, -1.0]),
        np.array([0.1, 0.0]),
        np.array([0.0, 0.2]),
        J,
        1e-3,
    )
    fb, ff = ctrl.compute(obs)
    dp = np.array([0.1, -0.2])
    expected = -10.0 * J.T @ dp - np.array([0.5 * 0.2, 0.0]) - np.array([0.1, -0.2])
    np.testing.assert_allclose(fb, expected, rtol=1e-15)
    np.testing.assert_array_equal(ff, 0.0)


def test_gains_accept_diagonal_matrix_and_reject_full():
    g = TaskSpaceGains(neutral=(0, math.pi / 2, 0), A=np.diag([0, 0, 0.05]))
    assert g.A == (0.0, 0.0, 0.05)
    with pytest.raises(tacitarm.ParameterError, match="A"):
        TaskSpaceGains(neutral=(0, 0, 0), A=np.ones((3, 3)))
