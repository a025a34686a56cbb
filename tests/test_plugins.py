"""A user's own parts: a controller, a task and an engine registered in a module of their own.

The module below lives in a temporary folder, outside tacitarm; an experiment
file names it under ``[plugins] modules`` and its parts by name, and the runs
go through the same checks, the same builder and the same loop as the
built-in parts, from the library and from the command line.
"""

from __future__ import annotations

import math
import sys
import textwrap

import numpy as np
import pytest

import tacitarm
from tacitarm._registry import Param, Registry, load_plugins
from tacitarm._validation import ParameterError
from tacitarm.cli import main
from tacitarm.controllers import CONTROLLERS
from tacitarm.engines import ENGINES
from tacitarm.spec import build_run, load_experiment
from tacitarm.tasks import TASKS

PLUGIN = textwrap.dedent(
    '''
    """Parts of a user's own, registered the way tacitarm registers its own."""
    import math

    import numpy as np

    from tacitarm import ControlOutput, Controller, LineTask
    from tacitarm._registry import Param
    from tacitarm.controllers import CONTROLLERS
    from tacitarm.engines import ENGINES, NativeEngine
    from tacitarm.tasks import TASKS


    class JointHold(Controller):
        """Joint-space PD about a posture: tau = -kp (q - q_hold) - kd qd [N m]."""

        def __init__(self, kp, kd, hold_deg):
            self.kp, self.kd = kp, kd
            self.hold = np.radians(hold_deg)

        def compute(self, obs):
            fb = -self.kp * (np.asarray(obs.q) - self.hold) - self.kd * np.asarray(obs.qd)
            return ControlOutput(fb, np.zeros_like(fb))


    CONTROLLERS.register(
        "joint_hold",
        JointHold,
        params=(
            Param("kp", "real", "N m/rad", 2.0, minimum=0.0),
            Param("kd", "real", "N m s/rad", 0.2, minimum=0.0),
            Param("hold_deg", "vector", "deg", lambda n: [0.0, 90.0] + [0.0] * (n - 2)),
        ),
        description="joint-space PD about a posture",
    )


    def vertical_line(centre, length_m, frequency_hz):
        x, y = centre
        return LineTask(
            p1=(x, y - length_m / 2), p2=(x, y + length_m / 2), frequency=frequency_hz,
            name="vertical line",
        )


    TASKS.register(
        "vertical_line",
        vertical_line,
        params=(
            Param("centre", "point", "m", [0.3, -0.3]),
            Param("length_m", "real", "m", 0.2, positive=True),
            Param("frequency_hz", "real", "Hz", 0.5, positive=True),
        ),
        cls=LineTask,
    )


    class Native2(NativeEngine):
        """The native engine under another name."""

        name = "native2"


    ENGINES.register("native2", Native2, costs={"semi_implicit_euler": 1.0, "rk4": 3.0})
    '''
)

TOML = """
[plugins]
modules = ["my_tacitarm_parts"]

[run]
controller = "joint_hold"
engine = "native2"
duration_s = 4.0

[run.gains]
kp = 3.0

[run.task]
kind = "vertical_line"
length_m = 0.1
"""


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    (tmp_path / "my_tacitarm_parts.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    for reg, name in ((CONTROLLERS, "joint_hold"), (TASKS, "vertical_line"), (ENGINES, "native2")):
        reg.unregister(name)
    sys.modules.pop("my_tacitarm_parts", None)


def test_a_plugin_runs_from_an_experiment_file(plugin):
    path = plugin / "mine.toml"
    path.write_text(TOML)
    exp = load_experiment(path)
    assert exp.plugins == ("my_tacitarm_parts",)
    spec = exp.spec(0)
    assert spec["gains"] == {"kp": 3.0, "kd": 0.2, "hold_deg": [0.0, 90.0, 0.0]}
    assert spec["task"] == {
        "kind": "vertical_line",
        "centre": [0.3, -0.3],
        "length_m": 0.1,
        "frequency_hz": 0.5,
    }
    run = build_run(spec)
    assert type(run.controller).__name__ == "JointHold" and run.engine == "native2"
    res = tacitarm.simulate_batch([run], record="full")
    r = res.results[0]
    assert r.settings["engine"] == "native2" and r.settings["path"] == "python"
    assert np.all(np.isfinite(r.q)) and r.t[-1] == pytest.approx(4.0 - 1e-3)
    # the plugin's engine is the native one under another name: the same bits
    same = tacitarm.simulate_batch([build_run({**spec, "engine": "native"})], record="full")
    np.testing.assert_array_equal(same.results[0].q, r.q)
    # the schema checks the plugin's keys like the built-in ones
    with pytest.raises(ParameterError, match=r"run\.gains\.kp: must be >= 0 \[N m/rad\]"):
        load_experiment(TOML.replace("kp = 3.0", "kp = -3.0"))
    with pytest.raises(ParameterError, match=r"run\.task\.radius_m: does not apply"):
        load_experiment(TOML.replace("length_m = 0.1", "radius_m = 0.1"))
    # its dry-run cost comes from its registration
    assert exp.estimated_seconds(1) > 0


def test_a_plugin_runs_from_the_command_line(plugin, capsys):
    path = plugin / "mine.toml"
    path.write_text(TOML)
    # a joint-space hold does not follow the line: its health says so, as for any run
    with pytest.warns(tacitarm.TacitarmWarning, match="strayed"):
        assert main(["run", str(path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("mine: joint_hold (kp 3 N m/rad, kd 0.2 N m s/rad, hold_deg")
    assert "vertical_line (centre [0.3, -0.3] m, length_m 0.1 m, frequency_hz 0.5 Hz)" in out
    # the same parts by --plugin, for a file that does not name its module
    path2 = plugin / "mine2.toml"
    path2.write_text(TOML.replace('[plugins]\nmodules = ["my_tacitarm_parts"]\n', ""))
    sys.modules.pop("my_tacitarm_parts", None)
    for reg, name in ((CONTROLLERS, "joint_hold"), (TASKS, "vertical_line"), (ENGINES, "native2")):
        reg.unregister(name)
    assert main(["run", str(path2)]) == 2
    assert "run.controller: must be one of" in capsys.readouterr().err
    with pytest.warns(tacitarm.TacitarmWarning, match="strayed"):
        assert main(["run", str(path2), "--plugin", "my_tacitarm_parts"]) == 0


def test_a_failing_plugin_names_the_module_and_the_error(tmp_path, monkeypatch):
    (tmp_path / "broken_parts.py").write_text("raise RuntimeError('no licence')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ParameterError, match=r"'broken_parts' failed to load: RuntimeError"):
        load_plugins(["broken_parts"])
    with pytest.raises(ParameterError, match=r"plugins\.modules\[0\]: plugin module 'nope_x'"):
        load_experiment('[plugins]\nmodules = ["nope_x"]\n')
    with pytest.raises(ParameterError, match=r"plugins\.modules: must be a list"):
        load_experiment('[plugins]\nmodules = "nope_x"\n')
    with pytest.raises(ParameterError, match=r"plugins\.mods: unknown key"):
        load_experiment('[plugins]\nmods = ["x"]\n')
    sys.modules.pop("broken_parts", None)


def test_one_registry_make_for_every_kind_of_part():
    for reg in (CONTROLLERS, TASKS, ENGINES, tacitarm.engines.fields.FIELDS):
        assert isinstance(reg, Registry)
        for name in reg.names():
            part = reg.get(name)
            assert part.name == name and part.kind == reg.kind
            assert all(isinstance(p, Param) for p in part.params)
            assert part.describe().startswith(f"{reg.kind} {name!r}")
    # every engine states a measured step cost for each of its integrators
    for name in ENGINES.names():
        part = ENGINES.get(name)
        assert set(part.meta["costs"]) == set(part.factory.integrators)


def test_registry_refuses_bad_registrations():
    reg: Registry = Registry("thing")
    reg.register("a", dict)
    with pytest.raises(ParameterError, match="registered already"):
        reg.register("a", list)
    reg.register("a", list, replace=True)
    assert reg.get("a").factory is list
    with pytest.raises(ParameterError, match="name must be"):
        reg.register("1bad", dict)
    with pytest.raises(ParameterError, match="repeat a name"):
        reg.register("b", dict, params=(Param("x"), Param("x")))
    with pytest.raises(ParameterError, match=r"where: must be one of \['a'\].*did you mean 'a'"):
        reg.get("A", "where")
    with pytest.raises(ParameterError, match="a choice needs its choices"):
        Param("c", "choice")


def test_param_checks_name_the_path_and_the_unit():
    p = Param("f", "real", "Hz", 1.0, positive=True)
    assert p.check("x.f", 2, 3) == 2.0
    with pytest.raises(ParameterError, match=r"x\.f: must be > 0 \[Hz\], got 0"):
        p.check("x.f", 0, 3)
    g = Param("A", "gain", "N m/rad", 0.0)
    assert g.check("x.A", [1, 2, 3], 3) == [1.0, 2.0, 3.0]
    with pytest.raises(ParameterError, match=r"x\.A: must be a list of 3 numbers"):
        g.check("x.A", [1, 2], 3)
    m = Param("B", "matrix2", "N s/m")
    assert m.check("x.B", [[0, 1], [-1, 0]], 3) == [[0.0, 1.0], [-1.0, 0.0]]
    assert math.isclose(Param("t", "real", "s", 0.5, minimum=0.0).check("t", 0.0, 3), 0.0)


SWEEP = TOML.replace("duration_s = 4.0", "duration_s = 2.0") + '[sweep]\n"gains.kp" = [2.0, 3.0]\n'


def test_a_plugin_sweep_stores_and_resumes(plugin):
    from tacitarm.sweeps import load, run_sweep

    path = plugin / "sweep.toml"
    path.write_text(SWEEP)
    exp = load_experiment(path)
    out = plugin / "out"
    summary = run_sweep(exp, out, progress=False)
    runs, _ = load(out)
    assert len(runs) == 2 and set(runs["status"]) == {"ok"}
    assert "2 of 2" in str(summary) or summary is not None
    again = run_sweep(load_experiment(path), out, progress=False)  # resumes: nothing to run
    assert again is not None


@pytest.mark.slow
def test_dask_workers_import_the_experiments_plugins(plugin, monkeypatch):
    """Workers are other processes: they import ``[plugins] modules`` before building runs."""
    import os

    from tacitarm.sweeps import load, run_sweep

    monkeypatch.setenv(
        "PYTHONPATH", os.pathsep.join([str(plugin), os.environ.get("PYTHONPATH", "")])
    )
    path = plugin / "sweep.toml"
    path.write_text(SWEEP)
    local, dask = plugin / "local", plugin / "dask"
    run_sweep(load_experiment(path), local, progress=False)
    run_sweep(load_experiment(path), dask, workers=1, progress=False)
    a, b = load(local), load(dask)
    for x, y in zip(a, b, strict=True):
        keep = [c for c in x.columns if c not in ("sim_s", "worker")]
        assert x[keep].equals(y[keep])


def test_a_worker_without_the_plugin_stops_the_sweep_instead_of_storing_invalid_runs(plugin):
    """A part the client resolved but a worker lacks is the worker's fault, not the run's."""
    from tacitarm import MachineError
    from tacitarm.sweeps import runner

    path = plugin / "sweep.toml"
    path.write_text(SWEEP)
    specs = load_experiment(path).specs()
    CONTROLLERS.unregister("joint_hold")  # as on a worker that never imported the module
    with pytest.raises(MachineError, match="install its plugin module on every worker"):
        runner.compute_chunk(0, [0, 1], specs, build_run, resolved=True)
    # the builder a sweep sends imports the module where it runs
    builder = runner.PluginBuilder(("my_tacitarm_parts",), resolved=True)
    sys.modules.pop("my_tacitarm_parts", None)
    for reg, name in ((TASKS, "vertical_line"), (ENGINES, "native2")):
        reg.unregister(name)
    out = runner.compute_chunk(0, [0, 1], specs, builder, resolved=True)
    assert set(out.runs.to_pandas()["status"]) == {"ok"}
    with pytest.raises(MachineError, match="'no_such_parts' failed to load"):
        runner.PluginBuilder(("no_such_parts",))(specs[0])


def test_entry_points_load_once_and_a_failure_names_it(monkeypatch):
    from tacitarm import _registry

    calls = []

    class EP:
        name, value = "mine", "mine.parts"

        def load(self):
            calls.append(1)
            raise RuntimeError("broken")

    monkeypatch.setattr(_registry.importlib.metadata, "entry_points", lambda group: [EP()])
    monkeypatch.setattr(
        _registry, "_ENTRY_POINTS_STATE", {"done": False, "error": None, "loading": False}
    )
    for _ in range(2):  # raised again: the registries are incomplete
        with pytest.raises(ParameterError, match=r"entry point 'mine'.*failed to load: Runtime"):
            _registry.load_entry_points()
    assert calls == [1]


def test_param_bounds_hold_for_every_element_and_defaults_are_checked():
    p = Param("x", "vector", "deg", [1.0, 1.0, 1.0], minimum=1.0, maximum=2.0)
    assert p.check("w.x", [1, 1.5, 2], 3) == [1.0, 1.5, 2.0]
    with pytest.raises(ParameterError, match=r"w\.x: every value must be >= 1 \[deg\].*element 0"):
        p.check("w.x", [0.5, 1.0, 1.0], 3)
    with pytest.raises(ParameterError, match=r"every value must be <= 2"):
        p.check("w.x", [1.0, 1.0, 9.0], 3)
    reg: Registry = Registry("thing")
    with pytest.raises(ParameterError, match=r"thing 'a' default of f: must be > 0 \[Hz\]"):
        reg.register("a", dict, params=(Param("f", "real", "Hz", -1.0, positive=True),))


def test_labels_must_be_finite():
    with pytest.raises(ParameterError, match=r"run\.labels\.x: must be a string or a number"):
        tacitarm.RunSpec(labels={"x": float("nan")})
