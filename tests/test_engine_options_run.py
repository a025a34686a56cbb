"""A run's engine options as its own field: ``Run.engine_options``, from the spec to the result.

They are checked by the engine's registered schema where the run is prepared
(:func:`tacitarm.simulation.run.prepare`), passed to the engine's constructor,
recorded in the result's ``settings`` when given, swept by a dotted path
(``"engine_options.erp"``), priced by a dry run, and given on the command
line (``--engine-option KEY=VALUE``). The tests that build an ODE world need
the ODE library.
"""

import dataclasses
import sys
import textwrap

import numpy as np
import pytest

import tacitarm
from tacitarm import ParameterError, RunSpec
from tacitarm.cli import main
from tacitarm.engines import ENGINES, NativeEngine, engine_options
from tacitarm.engines.ode import _lib
from tacitarm.simulation import SimulationSettings
from tacitarm.simulation.run import prepare
from tacitarm.spec import load_experiment

try:
    _lib.load()
    NO_ODE = None
except ParameterError as _exc:  # pragma: no cover - depends on the machine
    NO_ODE = f"the ODE shared library is not installed (apt install libode8): {_exc}"

needs_ode = pytest.mark.skipif(NO_ODE is not None, reason=NO_ODE or "")

QUICK = {"stepper": "quick", "erp": 0.5}


def _run(engine="ode", duration=2.0, **changes):
    run = RunSpec(engine=engine, controller="pd", duration_s=duration).to_run()
    return dataclasses.replace(run, **changes)


# --- the field and its one check ----------------------------------------------------------------
def test_prepare_checks_the_options_by_the_engines_schema():
    with pytest.raises(ParameterError) as info:
        prepare(3, _run(engine_options={"stpper": "quick"}), compiled=None, reset=True)
    msg = str(info.value)
    assert msg.startswith("runs[3]: engine_options.stpper: engine 'ode' has no option 'stpper'")
    assert "(given 'quick')" in msg and "'stepper'" in msg and "capsule_radius_m" in msg
    with pytest.raises(ParameterError, match=r"engine_options.erp: must be <= 1, got 1.5"):
        prepare(None, _run(engine_options={"erp": 1.5}), compiled=None, reset=True)
    with pytest.raises(ParameterError, match=r"engine_options: must be a table"):
        prepare(None, _run(engine_options=[("erp", 0.5)]), compiled=None, reset=True)


@pytest.mark.parametrize("engine", ["native", "mujoco"])
def test_engines_without_options_refuse_them_clearly(engine):
    run = _run(engine=engine, engine_options={"erp": 0.5})
    with pytest.raises(ParameterError) as info:
        prepare(None, run, compiled=None, reset=True)  # before the engine is built
    msg = str(info.value)
    assert f"engine {engine!r} has no option 'erp' (given 0.5)" in msg
    assert "it takes no options" in msg
    # none given, or an empty table: the engine's defaults
    for options in (None, {}):
        prepare(None, _run(engine="native", engine_options=options), compiled=None, reset=True)


def test_runspec_fills_the_field_only_when_given():
    assert _run().engine_options is None
    assert RunSpec(engine="ode", engine_options={"erp": 0.2}).to_run().engine_options is None
    run = RunSpec(engine="ode", engine_options=QUICK).to_run()
    assert run.engine == "ode" and type(run.engine) is str
    assert run.engine_options == {**engine_options("ode"), **QUICK}


def test_simulation_settings_check_and_keep_the_options():
    s = SimulationSettings(2.0, engine="ode", engine_options=QUICK)
    assert s.engine_options == {**engine_options("ode"), **QUICK}
    assert s.to_dict()["engine_options"] == s.engine_options
    assert SimulationSettings.from_dict(s.to_dict()) == s
    plain = SimulationSettings(2.0)
    assert "engine_options" not in plain.to_dict()  # only when given
    assert SimulationSettings.from_dict(plain.to_dict()) == plain
    with pytest.raises(ParameterError, match=r"engine 'native' has no option 'erp'"):
        SimulationSettings(2.0, engine_options={"erp": 0.5})
    with pytest.raises(ParameterError, match=r"engine_options.cfm: must be >= 0"):
        SimulationSettings(2.0, engine="ode", engine_options={"cfm": -1.0})


def test_a_native_result_records_no_options():
    res = tacitarm.simulate(RunSpec(controller="pd", duration_s=2.0))
    assert "engine_options" not in res.settings
    res = tacitarm.simulate_batch([_run(engine="native")], record="full").results
    assert "engine_options" not in res[0].settings


def test_replace_to_another_engine_drops_the_options_it_does_not_have():
    ode = RunSpec(engine="ode", controller="pd", duration_s=2.0, engine_options=QUICK)
    native = ode.replace(engine="native")
    assert native == RunSpec(controller="pd", duration_s=2.0)
    assert "engine_options" not in native.to_dict() and native.to_run().engine_options is None
    # options given with the change are kept (and checked against the new engine)
    back = native.replace(engine="ode", engine_options={"erp": 0.5})
    assert back.engine_options == {**engine_options("ode"), "erp": 0.5}
    with pytest.raises(ParameterError, match=r"engine 'native' has no option 'erp'"):
        ode.replace(engine="native", engine_options={"erp": 0.5})
    # the same engine keeps them, merged key by key
    merged = ode.replace(engine_options={"cfm": 1e-4})
    assert merged.engine_options == {**engine_options("ode"), **QUICK, "cfm": 1e-4}


def test_replace_keeps_the_options_that_the_new_engine_has_too():
    from tacitarm._registry import Param

    class Stiff(NativeEngine):
        name = "stiff_native"

        def __init__(self, arm, dt=1e-3, integrator="semi_implicit_euler", *, erp=0.2):
            super().__init__(arm, dt, integrator)
            self.erp = erp

    ENGINES.register(
        "stiff_native",
        Stiff,
        params=(Param("erp", "real", default=0.2, minimum=0.0, maximum=1.0),),
        costs={"semi_implicit_euler": 1.0, "rk4": 3.0},
    )
    try:
        ode = RunSpec(engine="ode", controller="pd", duration_s=2.0, engine_options=QUICK)
        other = ode.replace(engine="stiff_native")
        assert other.engine_options == {"erp": 0.5}  # the stepper is ODE's alone
        eng = prepare(None, other.to_run(), compiled=None, reset=True).engine
        assert type(eng) is Stiff and eng.erp == 0.5
    finally:
        ENGINES.unregister("stiff_native")


# --- ODE: built with them, recorded, batched, in a session ------------------------------------
@needs_ode
def test_simulate_builds_the_engine_with_them_and_records_them():
    r = _run()
    res = tacitarm.simulate(
        r.arm, r.controller, r.task, r.q0, duration=2.0, engine="ode", engine_options=QUICK
    )
    assert res.settings["engine"] == "ode"
    assert res.settings["engine_options"] == {**engine_options("ode"), **QUICK}
    spec = RunSpec(engine="ode", controller="pd", duration_s=2.0, engine_options=QUICK)
    same = tacitarm.simulate(spec)
    assert same.settings["engine_options"] == res.settings["engine_options"]
    with pytest.raises(ParameterError, match="got engine_options too"):
        tacitarm.simulate(spec, engine_options=QUICK)


@needs_ode
def test_a_batch_records_each_runs_options():
    specs = [RunSpec(engine="ode", controller="pd", duration_s=2.0)]
    specs.append(specs[0].replace(engine_options={"stepper": "quick", "quick_iterations": 3}))
    res = tacitarm.simulate_batch(specs, record="full", threads=1).results
    assert "engine_options" not in res[0].settings
    assert res[1].settings["engine_options"]["quick_iterations"] == 3
    assert not np.array_equal(res[0].q, res[1].q)  # 3 sweeps of the quick stepper differ


@needs_ode
@pytest.mark.slow  # the only default test of an ODE session: a loop of its own to compile
def test_a_session_builds_its_lanes_through_prepare_with_the_options():
    spec = RunSpec(engine="ode", controller="pd", duration_s=2.0, engine_options=QUICK)
    session = tacitarm.Session([spec, spec.replace(engine_options={"erp": 0.9})])
    engines = [p.engine for p in session._prepared]
    assert [e.erp for e in engines] == [0.5, 0.9]
    assert all(e.stepper == "quick" for e in engines)
    step = session.advance(100)
    assert np.all(step.ok) and np.all(np.isfinite(step.observation))


# --- sweeps and their dry-run cost -------------------------------------------------------------
ERP_SWEEP = """
[run]
engine = "ode"
controller = "pd"
duration_s = 2.0

[sweep]
"engine_options.erp" = [0.1, 0.2, 0.6]
"""


def test_a_sweep_of_an_engine_option_by_its_dotted_path():
    exp = load_experiment(ERP_SWEEP)
    assert exp.n_runs == 3 and exp.swept_columns() == ["engine_options.erp"]
    erps = [s.get("engine_options", {}).get("erp", 0.2) for s in exp.specs()]
    assert erps == [0.1, 0.2, 0.6]
    assert "engine_options" not in exp.spec(1)  # ODE's default: the plain run, its digest
    runs = exp.runs()
    assert runs[0].engine_options["erp"] == 0.1 and runs[1].engine_options is None
    # the run's engine's schema checks the swept values and keys
    with pytest.raises(ParameterError, match=r"engine_options.erp: must be <= 1, got 1.5"):
        load_experiment(ERP_SWEEP.replace("0.6]", "1.5]"))
    with pytest.raises(ParameterError, match=r"'epr' is not a key of run.engine_options"):
        load_experiment(ERP_SWEEP.replace('"engine_options.erp"', '"engine_options.epr"'))
    with pytest.raises(ParameterError, match=r"engine 'native' has no option 'erp'"):
        load_experiment(ERP_SWEEP.replace('engine = "ode"', 'engine = "native"'))
    with pytest.raises(ParameterError, match=r'sweep its keys \(for example "engine_options.'):
        load_experiment(ERP_SWEEP.replace('"engine_options.erp" = [0.1, 0.2, 0.6]',
                                          "engine_options = [1, 2]"))  # fmt: skip


def test_the_dry_run_estimate_prices_the_stepper():
    from tacitarm.spec.cost import FIXED_OVERHEAD_S, RUN_OVERHEAD_S, STEP_COST_S

    def steps_s(exp):  # the share of the estimate that the arm steps take
        return exp.estimated_seconds(threads=1) - RUN_OVERHEAD_S * exp.n_runs - FIXED_OVERHEAD_S

    world = load_experiment(ERP_SWEEP, expand=False)
    quick_text = ERP_SWEEP.replace("[sweep]", '[run.engine_options]\nstepper = "quick"\n\n[sweep]')
    quick = load_experiment(quick_text, expand=False)
    assert world.total_steps() == quick.total_steps() == 3 * 2000
    step = 2000 * 40 * STEP_COST_S  # one 2 s run on ODE's world stepper
    assert steps_s(world) == pytest.approx(3 * step)
    assert steps_s(quick) == pytest.approx(3 * 2.6 * step)  # measured: quick / world 2.6
    # a sweep over the stepper itself prices each run by its own stepper
    both = load_experiment(
        ERP_SWEEP.replace(
            '"engine_options.erp" = [0.1, 0.2, 0.6]',
            '"engine_options.stepper" = ["world", "quick"]',
        ),
        expand=False,
    )
    assert steps_s(both) == pytest.approx((1 + 2.6) * step)
    # expanded or not, the same estimate
    assert load_experiment(quick_text).estimated_seconds(1) == quick.estimated_seconds(1)
    assert load_experiment(ERP_SWEEP).estimated_seconds(1) == world.estimated_seconds(1)


def test_the_dry_run_command_prints_the_priced_estimate(tmp_path, capsys):
    def dry(text):
        path = tmp_path / "erp.toml"
        path.write_text(text)
        assert main(["sweep", str(path), "--dry-run", "--threads", "1"]) == 0
        out = capsys.readouterr().out
        return next(line for line in out.splitlines() if "estimated time" in line)

    world = dry(ERP_SWEEP)
    quick = dry(ERP_SWEEP.replace("[sweep]", '[run.engine_options]\nstepper = "quick"\n\n[sweep]'))
    assert world != quick


@needs_ode
@pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")
def test_a_sweep_over_erp_on_ode_runs_and_gives_a_table(tmp_path):
    pytest.importorskip("pyarrow")
    from tacitarm.sweeps import load, run_sweep

    path = tmp_path / "erp.toml"
    path.write_text(ERP_SWEEP)
    run_sweep(load_experiment(path), tmp_path / "out", progress=False, threads=1)
    runs, cycles = load(tmp_path / "out")
    assert len(runs) == 3 and set(runs["status"]) == {"ok"}
    assert sorted(runs["engine_options.erp"]) == [0.1, 0.2, 0.6]
    assert len(cycles) > 0


# --- the command line ----------------------------------------------------------------------------
def _err(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    return err[-1]


@needs_ode
@pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")
def test_run_takes_engine_options(capsys):
    argv = ["run", "pd-0kg", "--duration", "2", "--engine", "ode",
            "--engine-option", "stepper=quick", "--engine-option", "erp=0.5"]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "engine ode (stepper quick, erp 0.5)" in out.splitlines()[0]


@pytest.mark.parametrize(
    ("argv", "wanted"),
    [
        (["--engine", "ode", "--engine-option", "stpper=quick"],
         "--engine-option 'stpper=quick': engine_options.stpper: engine 'ode' has no option "
         "'stpper' (given 'quick')"),
        (["--engine", "ode", "--engine-option", "erp=1.5"],
         "--engine-option 'erp=1.5': engine_options.erp: must be <= 1, got 1.5"),
        (["--engine", "ode", "--engine-option", "erp"],
         "--engine-option 'erp': give KEY=VALUE"),
        (["--engine", "ode", "--engine-option", "quick_iterations=2.5"],
         "--engine-option 'quick_iterations=2.5': engine_options.quick_iterations: must be an "
         "integer"),
        (["--engine-option", "erp=0.5"],
         "--engine-option 'erp=0.5': engine_options.erp: engine 'native' has no option 'erp'"),
        (["--engine", "odd"], "--engine: must be one of ['mujoco', 'native', 'ode']"),
    ],
)  # fmt: skip
def test_run_names_a_bad_engine_option(argv, wanted, capsys):
    assert main(["run", "pd-0kg", "--duration", "2", *argv]) == 2
    line = _err(capsys)
    assert wanted in line, line


def test_option_values_read_as_toml_scalars_or_numbers():
    from tacitarm.cli._parser import parse_engine_options

    got = parse_engine_options(
        ["stepper=quick", "quick_iterations=7", "erp=.5", "cfm=1e-4", "inertia='geometry'"], "ode"
    )
    assert got == {
        "stepper": "quick",
        "quick_iterations": 7,
        "erp": 0.5,
        "cfm": 1e-4,
        "inertia": "geometry",
    }
    assert parse_engine_options(None, "native") == {}


def test_run_file_refuses_engine_options(tmp_path, capsys):
    path = tmp_path / "one.toml"
    path.write_text('[run]\nengine = "ode"\ncontroller = "pd"\nduration_s = 2.0\n')
    assert main(["run", str(path), "--engine-option", "erp=0.5"]) == 2
    line = _err(capsys)
    assert line.startswith("tacitarm: error: --engine-option changes a named scenario")
    assert "set run.engine_options in" in line


PLUGIN = textwrap.dedent(
    """
    from tacitarm.engines import ENGINES, NativeEngine


    class Native3(NativeEngine):
        name = "native3"


    ENGINES.register("native3", Native3, costs={"semi_implicit_euler": 1.0, "rk4": 3.0})
    """
)


def test_run_engine_choices_include_a_plugins_engine(tmp_path, monkeypatch, capsys):
    (tmp_path / "my_engine_plugin.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        argv = ["run", "pd-0kg", "--duration", "2", "--engine", "native3"]
        assert main(argv) == 2
        assert "--engine: must be one of" in _err(capsys)
        assert main([*argv, "--plugin", "my_engine_plugin"]) == 0
        assert "engine native3" in capsys.readouterr().out.splitlines()[0]
    finally:
        if "native3" in ENGINES:
            ENGINES.unregister("native3")
        sys.modules.pop("my_engine_plugin", None)
