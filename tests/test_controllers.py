"""The controller contract and the wall between controllers and dynamics."""

import ast
import math
from pathlib import Path

import numpy as np
import pytest

import tacitarm
from tacitarm import Controller, ControlOutput, FeedbackController, TaskSpaceGains, simulate
from tacitarm.paper import START_POSTURE, make_controller, paper_arm, paper_task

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
    "tacitarm._registry",  # the registry make: the standard library and _validation only
    "tacitarm.kernel",
    "tacitarm.controllers",
}


#: Calls that import a module named by their first argument.
IMPORTERS = {
    "__import__",
    "builtins.__import__",
    "importlib.import_module",
    "importlib.__import__",
}
DYNAMIC = "<computed module name>"


def _dotted(node: ast.expr) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        base = _dotted(node.value)
        return None if base is None else f"{base}.{node.attr}"
    return None


def imported_modules(source: str, package: str = "tacitarm.controllers") -> set[str]:
    """Every module ``source`` imports: import statements, ``__import__(...)`` and
    ``importlib.import_module(...)`` calls (under any alias); a computed name is
    reported as :data:`DYNAMIC`. Relative imports are resolved against ``package``."""
    tree = ast.parse(source)
    mods: set[str] = set()
    aliases: dict[str, str] = {}  # local name -> the module or function it stands for
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                mods.add(a.name)
                if a.asname:  # import a.b as x: x is a.b
                    aliases[a.asname] = a.name
                else:  # import a.b: binds a
                    aliases[a.name.split(".")[0]] = a.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                parent = parts[: len(parts) - node.level + 1]
                base = ".".join([*parent, base] if base else parent)
            for a in node.names:
                mods.add(f"{base}.{a.name}")
                aliases[a.asname or a.name] = f"{base}.{a.name}"
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        name = _dotted(node.func)
        if name is None:
            continue
        head, _, rest = name.partition(".")
        full = aliases.get(head, head) + (f".{rest}" if rest else "")
        if full in IMPORTERS or name in IMPORTERS:
            arg = node.args[0] if node.args else None
            if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                mods.add(arg.value)
            else:
                mods.add(DYNAMIC)
    return mods


def forbidden(mods: set[str]) -> set[str]:
    return {m for m in mods if not any(m == a or m.startswith(a + ".") for a in ALLOWED)}


def controller_sources(root: Path) -> list[Path]:
    """Every Python file of the package at ``root``, subfolders included."""
    return sorted(p for p in root.rglob("*.py") if "__pycache__" not in p.parts)


def _package_of(path: Path) -> str:
    rel = path.relative_to(CONTROLLERS.parent).with_suffix("")
    parts = rel.parts if rel.name != "__init__" else rel.parts[:-1]
    pkg = ("tacitarm", *parts)
    return ".".join(pkg if rel.name == "__init__" else pkg[:-1])


@pytest.mark.parametrize(
    "path", controller_sources(CONTROLLERS), ids=lambda p: str(p.relative_to(CONTROLLERS))
)
def test_controllers_cannot_import_the_dynamics(path):
    mods = imported_modules(path.read_text(), _package_of(path))
    assert not forbidden(mods), (path.name, forbidden(mods))


@pytest.mark.parametrize(
    "source",
    [
        "import tacitarm.model",
        "from tacitarm.model import mass_matrix",
        "from tacitarm import model",
        "from tacitarm.model.dynamics import lumped",
        "import tacitarm.engines.native.dynamics",
        "from tacitarm.engines.native import dynamics",
        "from tacitarm.arm.model import ArmParams",
        "from tacitarm import optimal",
        "import importlib",
        "from .. import engines",
        "__import__('tacitarm.engines')",
        "x = __import__(name)",
        "import builtins\nbuiltins.__import__('tacitarm.optimal')",
        "import importlib\nimportlib.import_module('tacitarm.engines.native')",
        "import importlib as il\nil.import_module('tacitarm.optimal.model')",
        "from importlib import import_module\nimport_module('tacitarm.arm.model')",
        "from importlib import import_module as im\nim('tacitarm.engines')",
        "def f():\n    return __import__('tacitarm.engines.native.dynamics')",
        "def f():\n    return __import__('tacitarm.model')",
    ],
)
def test_the_import_walker_catches_every_form(source):
    """Self-test on synthetic sources: each forbidden form is caught."""
    assert forbidden(imported_modules(source)), source


def test_the_import_walker_lets_allowed_imports_pass():
    source = (
        "import numpy as np\nfrom numba import njit\nfrom tacitarm import _validation as v\n"
        "from tacitarm.controllers.base import Controller\nfrom . import feedback\n"
        "np.sum([1])\n"
    )
    assert not forbidden(imported_modules(source))
    # a computed or forbidden name in an import call is caught even next to allowed ones
    assert forbidden(imported_modules(source + "__import__('numpy' + x)\n")) == {DYNAMIC}


def test_the_walk_reaches_subfolders(tmp_path):
    (tmp_path / "sub" / "deeper").mkdir(parents=True)
    for rel in ("a.py", "sub/b.py", "sub/deeper/c.py"):
        (tmp_path / rel).write_text("")
    found = [p.relative_to(tmp_path).as_posix() for p in controller_sources(tmp_path)]
    assert found == ["a.py", "sub/b.py", "sub/deeper/c.py"]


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


@pytest.mark.parametrize(
    "value",
    [[1, -1, 2], (1.0, float("nan"), 2.0), [0.0, float("inf"), 0.0], [1.0, 2.0], [[1.0, 2.0]]],
)
def test_a_bad_per_joint_gain_list_gets_the_numpy_path_message(value):
    # the plain-list fast path of diagonal() returns only lists that pass; one that
    # fails gets the message of the general path, which prints the array it built
    import numpy as np

    from tacitarm import _validation as v

    with pytest.raises(v.ParameterError) as fast:
        v.diagonal("gains.A", value, 3)
    try:
        arr = np.asarray(value, dtype=float)
    except ValueError:
        arr = None
    with pytest.raises(v.ParameterError) as general:
        v.diagonal("gains.A", arr if arr is not None and arr.ndim == 1 else value, 3)
    assert str(fast.value) == str(general.value)
    assert v.diagonal("gains.A", [0.0, 1, 2.5], 3) == (0.0, 1.0, 2.5)
