"""A plugin's controller through a RunSpec's TOML and pickle, and on the command line.

The module below lives in a temporary folder, outside tacitarm. A run spec of
its controller writes the module under ``[plugins] modules``, so that its TOML
text reads back in a fresh process (which has not imported the plugin); and
``tacitarm run SCENARIO --plugin MODULE --controller NAME`` runs it.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import textwrap
import tomllib

import pytest

import tacitarm
from tacitarm import RunSpec
from tacitarm._validation import ParameterError
from tacitarm.cli import main
from tacitarm.controllers import CONTROLLERS

MODULE = "my_spec_plugin_parts"

PLUGIN = textwrap.dedent(
    '''
    """A controller of a user's own: joint-space PD about the start posture."""
    import numpy as np

    from tacitarm import ControlOutput, Controller
    from tacitarm._registry import Param
    from tacitarm.controllers import CONTROLLERS


    class HoldStart(Controller):
        """tau = -kp (q - q_hold) - kd qd [N m]."""

        def __init__(self, kp, kd):
            self.kp, self.kd = kp, kd
            self.hold = np.radians([0.0, 90.0, 0.0])

        def compute(self, obs):
            q, qd = np.asarray(obs.q), np.asarray(obs.qd)
            fb = -self.kp * (q - self.hold[: q.size]) - self.kd * qd
            return ControlOutput(fb, np.zeros_like(fb))


    CONTROLLERS.register(
        "hold_start",
        HoldStart,
        params=(
            Param("kp", "real", "N m/rad", 2.0, minimum=0.0),
            Param("kd", "real", "N m s/rad", 0.2, minimum=0.0),
        ),
        description="joint-space PD about the start posture",
    )
    '''
)


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    (tmp_path / f"{MODULE}.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path
    CONTROLLERS.unregister("hold_start")
    sys.modules.pop(MODULE, None)


def _forget_plugin() -> None:
    CONTROLLERS.unregister("hold_start")
    sys.modules.pop(MODULE, None)


def test_a_plugin_spec_round_trips_through_toml(plugin):
    tacitarm._registry.load_plugins([MODULE])
    spec = RunSpec(controller="hold_start", gains={"kp": 3.0}, duration_s=4.0)
    assert spec.plugins == (MODULE,)
    text = spec.to_toml()
    assert tomllib.loads(text)["plugins"] == {"modules": [MODULE]}
    # read back where the plugin is not imported yet: the text imports it
    _forget_plugin()
    back = RunSpec.from_toml(text)
    assert back == spec and back.to_dict() == spec.to_dict()
    assert back.plugins == (MODULE,) and back.to_toml() == text
    assert back.replace(duration_s=6.0).plugins == (MODULE,)
    # and so does a pickle
    data = pickle.dumps(spec)
    _forget_plugin()
    assert pickle.loads(data) == spec


def test_a_plugin_spec_reads_back_in_a_fresh_process(plugin):
    tacitarm._registry.load_plugins([MODULE])
    path = plugin / "run.toml"
    path.write_text(RunSpec(controller="hold_start", duration_s=4.0).to_toml())
    code = (
        "import sys; from tacitarm import RunSpec; "
        "s = RunSpec.from_toml(sys.argv[1]); print(s.controller, s.gains['kp'])"
    )
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(plugin), os.environ.get("PYTHONPATH", "")]),
    }
    out = subprocess.run(
        [sys.executable, "-c", code, str(path)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["hold_start", "2.0"]


def test_a_run_of_tacitarm_parts_has_no_plugins_table():
    spec = RunSpec(controller="pd")
    assert spec.plugins == ()
    assert "plugins" not in tomllib.loads(spec.to_toml())


def test_cli_controller_of_a_plugin(plugin, capsys):
    argv = ["run", "pd-0kg", "--duration", "4", "--plugin", MODULE, "--controller", "hold_start"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert out.startswith("pd-0kg (4 s, controller hold_start): hold_start (kp 2 N m/rad")
    # its gains by --k do not exist: the error names the key and the controller
    assert main([*argv, "--k", "30"]) == 2
    err = capsys.readouterr().err
    assert "run.gains.k" in err and "hold_start" in err
    # without --plugin, the name is unknown: the error names the value and the choices
    _forget_plugin()
    assert main(["run", "pd-0kg", "--controller", "hold_start"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("tacitarm: error: --controller: must be one of [")
    assert all(repr(name) in err for name in CONTROLLERS.names())
    assert "--plugin" in err and "got 'hold_start'" in err


def test_cli_controller_choices_are_the_registry(capsys):
    assert main(["run", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert all(name in out for name in CONTROLLERS.names())
    with pytest.raises(ParameterError, match="--controller: must be one of"):
        CONTROLLERS.get("lqr", "--controller")
