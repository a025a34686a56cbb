"""Experiment files: defaults, sweeps, samples, digests, validation messages, examples."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import tacitarm
from tacitarm import ParameterError
from tacitarm import spec as ex
from tacitarm.controllers import CONTROLLERS
from tacitarm.paper import setup as presets
from tacitarm.sweeps import (
    Experiment,
    build_run,
    load_experiment,
    resolve_run,
)
from tacitarm.tasks import TASKS

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

ISSUE_EXAMPLE = """
[run]
controller = "tacit"        # pd | tacit | high_gain_pd | any registered controller
load_kg = 0.5
duration_s = 70.0

[run.gains]
k = 20.0
C = 0.15

[run.task]
kind = "line"
tilt_deg = 0.0

[sweep]                      # keys are dotted paths into [run]; lists combine as a grid
"gains.k" = [10.0, 20.0, 40.0]
"gains.C" = { linspace = [0.05, 0.3, 6] }
load_kg = [0.0, 0.5, 1.0]
"""


# --- the issue's example and the defaults ----------------------------------------------------
def test_issue_example_verbatim():
    e = load_experiment(ISSUE_EXAMPLE)
    assert isinstance(e, Experiment)
    assert len(e) == e.n_runs == 3 * 6 * 3
    assert e.swept_columns() == ["gains.k", "gains.C", "load_kg"]
    assert e.sweep["grid"]["gains.C"] == [0.05, 0.1, 0.15, 0.2, 0.25, 0.3]  # rounded: 0.15 exact
    # grid order: the last key varies fastest
    assert [e.swept_values(i)["load_kg"] for i in range(4)] == [0.0, 0.5, 1.0, 0.0]
    assert e.swept_values(3) == {"gains.k": 10.0, "gains.C": 0.1, "load_kg": 0.0}
    specs = e.specs()
    assert len(specs) == 54
    for i, s in enumerate(specs):
        sv = e.swept_values(i)
        assert s["gains"]["k"] == sv["gains.k"] and s["gains"]["C"] == sv["gains.C"]
        assert s["load_kg"] == sv["load_kg"] and s["duration_s"] == 70.0
    assert e.run["load_kg"] == 0.5 and e.run["controller"] == "tacit"
    json.dumps(e.run)  # JSON-ready


def test_empty_file_is_the_papers_tacit_run():
    e = load_experiment("")
    assert e.n_runs == 1 and e.swept_columns() == [] and e.swept_values(0) == {}
    run = build_run(e.spec(0))
    assert run.arm == presets.paper_arm(0.0)
    assert run.controller.gains == presets.paper_gains()
    assert isinstance(run.controller, tacitarm.TacitLearningController)
    task = run.task
    ref = presets.paper_task()
    assert (task.p1, task.p2, task.frequency, task.tilt) == (ref.p1, ref.p2, 0.5, 0.0)
    assert np.allclose(run.q0, presets.START_POSTURE)
    assert (run.duration, run.dt, run.integrator, run.engine) == (
        70.0,
        1e-3,
        "semi_implicit_euler",
        "native",
    )
    assert run.field is None and e.run["record"] == "cycles"


@pytest.mark.parametrize(("name", "k", "cls"), [("pd", 20.0, tacitarm.FeedbackController),
                                                ("high_gain_pd", 80.0,
                                                 tacitarm.FeedbackController),
                                                ("tacit", 20.0,
                                                 tacitarm.TacitLearningController)])  # fmt: skip
def test_controller_defaults_follow_the_controller(name, k, cls):
    e = load_experiment(f'[run]\ncontroller = "{name}"\nload_kg = 0.5\n')
    run = build_run(e.spec(0))
    assert type(run.controller) is cls and run.controller.gains.k == k
    assert run.arm == presets.paper_arm(0.5)
    assert run.controller.gains == presets.controller_gains(name)


def test_swept_controller_takes_its_own_default_gains():
    e = load_experiment(EXAMPLES / "table1.toml")
    ks = {(s["controller"], s["load_kg"]): s["gains"]["k"] for s in e.specs()}
    assert ks == {("pd", 0.0): 20.0, ("pd", 0.5): 20.0, ("tacit", 0.0): 20.0,
                  ("tacit", 0.5): 20.0, ("high_gain_pd", 0.0): 80.0,
                  ("high_gain_pd", 0.5): 80.0}  # fmt: skip


def test_build_run_gives_fresh_controllers_and_meta():
    e = load_experiment(ISSUE_EXAMPLE)
    a, b = build_run(e.spec(0)), build_run(e.spec(0))
    assert a.controller is not b.controller
    assert a.meta["controller_name"] == "tacit"


def test_resolution_is_idempotent_and_documents_round_trip():
    e = load_experiment(ISSUE_EXAMPLE)
    assert resolve_run(e.run) == e.run
    for s in e.specs()[:5]:
        assert resolve_run(s) == s
    again = Experiment.from_dict(e.to_dict())
    assert again.digest() == e.digest() and again.specs() == e.specs()
    json.dumps(e.to_dict())


# --- digests and changes ---------------------------------------------------------------------
def test_digest_ignores_formatting_comments_and_written_defaults():
    e = load_experiment(ISSUE_EXAMPLE)
    squashed = re.sub(r"#.*", "", ISSUE_EXAMPLE).replace(" = ", "=")
    assert load_experiment(squashed).digest() == e.digest()
    with_defaults = ISSUE_EXAMPLE.replace("tilt_deg = 0.0", "tilt_deg = 0\nfrequency_hz = 0.5")
    assert load_experiment(with_defaults).digest() == e.digest()
    assert re.fullmatch(r"[0-9a-f]{64}", e.digest())
    changed = load_experiment(
        ISSUE_EXAMPLE.replace("load_kg = [0.0, 0.5, 1.0]", "load_kg = [0.0]")
    )
    assert changed.digest() != e.digest()


def test_describe_changes_names_what_changed():
    old = load_experiment(ISSUE_EXAMPLE)
    assert old.describe_changes(load_experiment(ISSUE_EXAMPLE)) == []
    new = load_experiment(
        ISSUE_EXAMPLE.replace("duration_s = 70.0", "duration_s = 60.0").replace(
            "[10.0, 20.0, 40.0]", "[10.0, 20.0]"
        )
    )
    lines = new.describe_changes(old)
    assert "run.duration_s: 70.0 -> 60.0" in lines
    assert 'sweep."gains.k": [10.0, 20.0, 40.0] -> [10.0, 20.0]' in lines
    assert "number of runs: 54 -> 36" in lines
    # the same tables, other resolved runs: a swept controller with another default
    a = load_experiment('[sweep]\ncontroller = ["pd", "high_gain_pd"]\n')
    b = load_experiment('[run.gains]\nk = 20.0\n[sweep]\ncontroller = ["pd", "high_gain_pd"]\n')
    assert any("run.gains.k: 80.0 -> 20.0" in line for line in b.describe_changes(a))


# --- values of a sweep -------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("spec", "values"),
    [
        ("[1.0, 2.0]", [1.0, 2.0]),
        ("{ values = [3.0] }", [3.0]),
        ("{ linspace = [0.0, 1.0, 5] }", [0.0, 0.25, 0.5, 0.75, 1.0]),
        ("{ linspace = [0.3, 0.3, 1] }", [0.3]),
        ("{ geomspace = [1.0, 100.0, 3] }", [1.0, 10.0, 100.0]),
        ("{ logspace = [-1, 1, 3] }", [0.1, 1.0, 10.0]),
        ("{ range = [0.0, 1.0, 0.25] }", [0.0, 0.25, 0.5, 0.75]),
        ("{ range = [1.0, 0.0, -0.5] }", [1.0, 0.5]),
        ("{ range = [0.0, 0.3, 0.1] }", [0.0, 0.1, 0.2]),
    ],
)
def test_sweep_value_specs(spec, values):
    e = load_experiment(f"[run]\nduration_s = 4.0\n[sweep]\nload_kg = {spec}\n")
    assert e.sweep["grid"]["load_kg"] == values
    assert [s["load_kg"] for s in e.specs()] == values


def test_integer_range_stays_integer_and_unquoted_dotted_keys_work():
    e = load_experiment(
        '[run.task]\nkind = "centre_out"\nn_trials = 2\n'
        "[sweep]\ntask.seed = { range = [0, 6, 2] }\ngains.k = [10.0, 20.0]\n"
    )
    assert e.swept_columns() == ["task.seed", "gains.k"]
    assert [s["task"]["seed"] for s in e.specs()] == [0, 0, 2, 2, 4, 4]
    assert e.spec(0)["duration_s"] == 2 * 2.0  # all the trials by default


def test_indexed_paths():
    text = (
        "[sweep]\n"
        '"gains.C.2" = [0.1, 0.2]\n'
        '"q0_deg.1" = [80.0, 100.0]\n'
        '"segments.0.mass_kg" = [0.5]\n'
        "[run]\n"
        "segments = [{ length_m = 0.3, mass_kg = 1.0, com_m = 0.15, inertia_kg_m2 = 0.01 },"
        " { length_m = 0.3, mass_kg = 0.5, com_m = 0.15, inertia_kg_m2 = 0.005 },"
        " { length_m = 0.1, mass_kg = 0.2, com_m = 0.05, inertia_kg_m2 = 0.001 }]\n"
    )
    e = load_experiment(text)
    assert e.run["arm"] == "custom" and e.run["mass_scale"] == 1.0
    assert [s["gains"]["C"] for s in e.specs()] == [[0.15, 0.15, 0.1]] * 2 + [
        [0.15, 0.15, 0.2]
    ] * 2
    assert [s["q0_deg"][1] for s in e.specs()] == [80.0, 100.0, 80.0, 100.0]
    run = build_run(e.spec(3))
    assert run.arm.segments[0].mass == 0.5
    assert run.controller.gains.C == (0.15, 0.15, 0.2)
    assert math.isclose(run.q0[1], math.radians(100.0))


def test_de_leva_arm_and_field_and_centre_out():
    e = load_experiment(
        '[run]\narm = "de_leva"\nbody_mass_kg = 60.0\nn_links = 2\nq0_deg = [0.0, 90.0]\n'
        '[run.field]\nkind = "curl"\nb = 2.0\n'
        '[run.task]\nkind = "centre_out"\nn_trials = 3\nradius_m = 0.05\n'
    )
    s = e.spec(0)
    assert s["gains"]["A"] == [0.0, 0.05] and s["gains"]["neutral_deg"] == [0.0, 90.0]
    run = build_run(s)
    assert run.arm.n_joints == 2 and run.field == tacitarm.VelocityField.curl(2.0)
    assert isinstance(run.task, tacitarm.CentreOutTask) and run.duration == 6.0
    m = load_experiment('[run.field]\nkind = "matrix"\nB = [[0.0, 1.0], [-1.0, 0.5]]\n')
    assert build_run(m.spec(0)).field == tacitarm.VelocityField(((0.0, 1.0), (-1.0, 0.5)))


# --- samples ---------------------------------------------------------------------------------
def _sample_text(method: str, n: int, seed: int = 3, log: str = "") -> str:
    return (
        "[sweep]\nload_kg = [0.0, 0.5]\n[sweep.sample]\n"
        f'method = "{method}"\nn = {n}\nseed = {seed}\n'
        'ranges = { "gains.k" = [5.0, 80.0], "gains.C" = [0.02, 0.6] }\n' + log
    )


def test_latin_hypercube_fills_every_stratum_once():
    n = 40
    e = load_experiment(_sample_text("lhs", n))
    assert e.n_runs == 2 * n
    assert e.swept_columns() == ["load_kg", "gains.k", "gains.C"]
    pts = [e.swept_values(i) for i in range(n)]  # the first grid point, every sample
    for key, (lo, hi) in (("gains.k", (5.0, 80.0)), ("gains.C", (0.02, 0.6))):
        u = np.array([(p[key] - lo) / (hi - lo) for p in pts])
        assert sorted(np.floor(u * n).astype(int)) == list(range(n))
    # every grid point takes the same samples, in the same order
    assert [e.swept_values(n + i)["gains.k"] for i in range(n)] == [p["gains.k"] for p in pts]
    assert load_experiment(_sample_text("lhs", n)).digest() == e.digest()  # seeded
    assert load_experiment(_sample_text("lhs", n, seed=4)).digest() != e.digest()


def test_random_and_log_samples_lie_in_their_ranges():
    e = load_experiment(_sample_text("random", 200, log='log = ["gains.k"]\n'))
    k = np.array([e.swept_values(i)["gains.k"] for i in range(200)])
    assert k.min() >= 5.0 and k.max() <= 80.0
    assert np.median(k) < 0.5 * (5.0 + 80.0) - 10.0  # log-uniform: the median near 20
    assert all(s["gains"]["k"] == e.swept_values(i)["gains.k"] for i, s in enumerate(e.specs()))


# --- controllers -------------------------------------------------------------------------------
def test_register_a_controller():
    from tacitarm._registry import Param

    def soft_pd(k, B):
        g = tacitarm.TaskSpaceGains(neutral=(0.0, 1.5707963267948966, 0.0), k=k, B=B)
        return tacitarm.FeedbackController(g)

    params = (Param("k", "real", "N/m", 5.0, minimum=0.0), Param("B", "gain", "N m s/rad", 0.01))
    part = CONTROLLERS.register("soft_pd", soft_pd, params=params, description="soft")
    try:
        assert part.name == "soft_pd" and "soft_pd" in CONTROLLERS.names()
        e = load_experiment('[run]\ncontroller = "soft_pd"\n')
        run = build_run(e.spec(0))
        assert type(run.controller) is tacitarm.FeedbackController
        assert run.controller.gains.k == 5.0
        with pytest.raises(ParameterError, match="registered already"):
            CONTROLLERS.register("soft_pd", tacitarm.FeedbackController)
        with pytest.raises(ParameterError, match=r"run\.gains\.q: unknown key"):
            load_experiment('[run]\ncontroller = "soft_pd"\ngains = { q = 1.0 }\n')
        with pytest.raises(ParameterError, match=r"run\.gains\.k: must be >= 0"):
            load_experiment('[run]\ncontroller = "soft_pd"\ngains = { k = -1.0 }\n')
    finally:
        CONTROLLERS.unregister("soft_pd")
    with pytest.raises(ParameterError, match=r"run\.controller: must be one of"):
        load_experiment('[run]\ncontroller = "soft_pd"\n')


# --- validation messages -----------------------------------------------------------------------
ERRORS = [
    # unknown keys, with a did-you-mean
    ("[run]\nload = 0.5\n", "run.load: unknown key", "did you mean 'load_kg'"),
    ("[run.gains]\nc = 0.2\n", "run.gains.c: unknown key", "did you mean 'C'"),
    ("[run.task]\ntilt = 10.0\n", "run.task.tilt: unknown key", "did you mean 'tilt_deg'"),
    ("[runs]\nload_kg = 1\n", "experiment.runs: unknown key at the top level", "'run'"),
    ('[run]\ncontroller = "tacitt"\n', "run.controller: must be one of", "did you mean 'tacit'"),
    # a key of another kind
    ("[run]\nbody_mass_kg = 70.0\n", "run.body_mass_kg: does not apply to arm = 'paper'", ""),
    (
        '[run.task]\nkind = "centre_out"\ntilt_deg = 5.0\n',
        "run.task.tilt_deg: does not apply",
        "centre_out",
    ),
    # wrong types
    ('[run]\nload_kg = "heavy"\n', "run.load_kg: must be a number [kg], got 'heavy'", ""),
    ("[run.gains]\nC = [0.1, 0.2]\n", "run.gains.C: must be a list of 3 numbers", ""),
    ("[run.gains]\nk = true\n", "run.gains.k: must be a number [N/m], got True", ""),
    ("[run]\ngains = 5\n", "run.gains: must be a table, got 5", ""),
    ("[run]\nq0_deg = [0, 90]\n", "run.q0_deg: must be a list of 3 numbers [deg]", ""),
    ("[run]\nstart = 1979-05-27\n", "run.start: unknown key", ""),
    # out of range
    ("[run]\nload_kg = -1.0\n", "run.load_kg: must be >= 0 [kg], got -1.0", ""),
    ("[run.gains]\nC = -0.1\n", "run.gains.C: must be >= 0 [1/s], got -0.1", ""),
    ("[run]\nduration_s = nan\n", "run.duration_s: must be a finite number [s], got nan", ""),
    ("[run]\ndt_s = 0.0015\n", "run.dt_s: must divide the task's 2 s cycle", ""),
    ("[run]\nduration_s = 3.0005\n", "run.duration_s: must be a whole number of steps", ""),
    ("[run]\nduration_s = 1.0\n", "run.duration_s: must be at least one 2 s cycle", ""),
    ('[run]\nrecord = "every:0"\n', "run.record: must be 'cycles', 'full' or 'every:K'", ""),
    ("[run.task]\np1 = [0.3, -0.3]\np2 = [0.3, -0.3]\n", "run.task.p2: must differ from p1", ""),
    (
        "[run]\nsegments = [{ length_m = 0.3, mass_kg = 1.0, com_m = 0.5, inertia_kg_m2 = 0.1 },"
        " { length_m = 0.3, mass_kg = 1.0, com_m = 0.1, inertia_kg_m2 = 0.1 }]\n",
        "run (arm): segment.com [m] must lie within the segment",
        "",
    ),
    # the sweep
    ("[sweep]\n", "sweep: is empty", ""),
    ('[sweep]\n"gains.k" = []\n', 'sweep."gains.k": the list of values is empty', ""),
    (
        '[sweep]\n"gains.k" = [10.0, 20.0, -5.0]\n',
        'sweep."gains.k"[2]: run.gains.k: must be >= 0',
        "-5.0",
    ),
    ('[sweep]\n"gains.k" = 5.0\n', 'sweep."gains.k": must be a list of values or a table', ""),
    ('[sweep]\n"gains.k" = { linspace = [1, 2] }\n', "must be [start, stop, n] (linspace)", ""),
    (
        '[sweep]\n"gains.k" = { linspace = [1, 2, 0] }\n',
        'sweep."gains.k".linspace[2]: must be >= 1',
        "",
    ),
    ('[sweep]\n"gains.k" = { lnspace = [1, 2, 3] }\n', "did you mean 'linspace'", ""),
    ("[sweep]\nload_kg = { range = [1.0, 0.0, 0.5] }\n", "holds no value", ""),
    ('[sweep]\n"gains.k" = { geomspace = [0.0, 2, 3] }\n', "start and stop must be > 0", ""),
    ('[sweep]\n"gains.q" = [1.0]\n', "'q' is not a key of run.gains", ""),
    (
        "[sweep]\nlaod_kg = [1.0]\n",
        "sweep.laod_kg: 'laod_kg' is not a key of [run]",
        "did you mean 'load_kg'",
    ),
    ('[sweep]\n"load_kg.mass" = [1.0]\n', "'load_kg.mass' leads into nothing", ""),
    ('[sweep]\n"gains" = [1.0]\n', "run.gains is a table; sweep its keys", ""),
    (
        '[sweep]\n"gains.C.3" = [0.1]\n',
        'sweep."gains.C.3"[0]: run: run.gains.C.3: index 3 is out',
        "",
    ),
    ('[sweep]\nrecord = ["full"]\n', "record cannot be swept", ""),
    ('[sweep]\n"task.tilt_deg" = [1.0]\ntask.tilt_deg = [2.0]\n', "the key is given twice", ""),
    ('[sweep]\n"q0_deg" = [[0, 90, 0]]\n"q0_deg.1" = [80.0]\n', "overlaps sweep.q0_deg", ""),
    (
        '[run.task]\nkind = "centre_out"\n[sweep]\n"task.tilt_deg" = [1.0]\n',
        'sweep."task.tilt_deg"[0]: run.task.tilt_deg: does not apply',
        "",
    ),
    ('[sweep]\ncontroller = ["pd", "tacitt"]\n', "sweep.controller[1]: run.controller", "tacitt"),
    # samples
    (
        '[sweep.sample]\nn = 5\nranges = { "gains.C" = [0.3, 0.05] }\n',
        'sweep.sample.ranges."gains.C": low must be < high, got [0.3, 0.05]',
        "",
    ),
    ('[sweep.sample]\nranges = { "gains.C" = [0.05, 0.3] }\n', "sweep.sample.n: missing", ""),
    (
        '[sweep.sample]\nn = 3\nmethod = "sobol"\nranges = { "gains.C" = [0.05, 0.3] }\n',
        "sweep.sample.method: must be one of ['lhs', 'random']",
        "",
    ),
    (
        '[sweep]\n"gains.C" = [0.1]\n[sweep.sample]\nn = 3\n'
        'ranges = { "gains.C" = [0.05, 0.3] }\n',
        "is swept twice",
        "",
    ),
    (
        '[sweep.sample]\nn = 3\nranges = { "gains.A" = [0.0, 0.3] }\n',
        "only a key that holds a real number can be sampled",
        "",
    ),
    (
        '[sweep.sample]\nn = 3\nranges = { "gains.k" = [-5.0, 30.0] }\n',
        'sweep.sample.ranges."gains.k": run.gains.k: must be >= 0',
        "",
    ),
    (
        '[sweep.sample]\nn = 3\nranges = { "gains.k" = [0.0, 30.0] }\nlog = ["gains.k"]\n',
        "a log-scale range must have low > 0",
        "",
    ),
    (
        '[sweep]\n"gains.k" = { linspace = [1, 2, 1000] }\n'
        "load_kg = { linspace = [0, 1, 1001] }\n",
        "expands to 1001000 runs, more than the 1000000 allowed",
        "",
    ),
    # the file itself
    ("[run\n", "experiment text is not valid TOML", ""),
    ("name = 5\n", "name: must be a non-empty string, got 5", ""),
]


@pytest.mark.parametrize(("text", "message", "also"), ERRORS)
def test_mistakes_name_their_key_path(text, message, also):
    with pytest.raises(ParameterError) as info:
        load_experiment(text)
    assert message in str(info.value)
    assert also in str(info.value)


def test_combination_errors_name_the_run():
    text = '[sweep]\narm = ["paper", "de_leva"]\n"arm_links" = [1]\n'
    with pytest.raises(ParameterError, match="'arm_links' is not a key of"):
        load_experiment(text)
    text = '[sweep]\nn_links = [2, 3]\n[run]\narm = "de_leva"\nq0_deg = [0.0, 90.0, 0.0]\n'
    with pytest.raises(ParameterError, match=r"sweep.n_links\[0\]: run.q0_deg: must be a list"):
        load_experiment(text)


def test_files(tmp_path):
    with pytest.raises(ParameterError, match="does not exist"):
        load_experiment(tmp_path / "missing.toml")
    with pytest.raises(ParameterError, match="does not exist"):
        load_experiment(str(tmp_path / "missing.toml"))
    f = tmp_path / "mine.toml"
    f.write_text("[run]\nload_kg = 0.5\n")
    e = load_experiment(f)
    assert e.name == "mine" and e.source == str(f)
    assert load_experiment(str(f)).digest() == e.digest()
    f.write_bytes(b"\xff\xfe[run]")
    with pytest.raises(ParameterError, match="not UTF-8"):
        load_experiment(f)
    with pytest.raises(ParameterError, match="is a folder"):
        load_experiment(Path(tmp_path))
    with pytest.raises(ParameterError, match="a TOML file's path, its text or a mapping"):
        load_experiment(5)  # type: ignore[arg-type]


def test_estimated_seconds():
    e = load_experiment(EXAMPLES / "gain_atlas.toml")
    one, two = e.estimated_seconds(1), e.estimated_seconds(2)
    steps = e.total_steps()
    assert steps == 2028 * 70_000
    assert math.isclose(
        one, steps * ex.STEP_COST_S + 2028 * ex.RUN_OVERHEAD_S + ex.FIXED_OVERHEAD_S
    )
    assert two < one
    plain = load_experiment("").estimated_seconds(1)
    rk4 = load_experiment('[run]\nintegrator = "rk4"\n').estimated_seconds(1)
    mj = load_experiment('[run]\nengine = "mujoco"\n').estimated_seconds(1)
    mj_rk4 = load_experiment('[run]\nengine = "mujoco"\nintegrator = "rk4"\n')
    assert plain < rk4 < mj < mj_rk4.estimated_seconds(1)
    # every engine and integrator has its measured factor
    from tacitarm.engines import ENGINES

    for name in ENGINES.names():
        part = ENGINES.get(name)
        assert set(part.meta["costs"]) == set(part.factory.integrators), name
    with pytest.raises(ParameterError, match="threads"):
        e.estimated_seconds(0)


def test_sweep_refuses_a_record_it_would_not_keep(tmp_path):
    from tacitarm.sweeps import run_sweep

    e = load_experiment(
        '[run]\nrecord = "full"\nduration_s = 2.0\n[sweep]\nload_kg = [0.0, 0.5]\n'
    )
    msg = r"run\.record: a sweep stores per-cycle tables .* got 'full'"
    with pytest.raises(ParameterError, match=msg):
        ex.check_sweep(e.specs())
    with pytest.raises(ParameterError, match=msg):
        run_sweep(e, tmp_path / "s", progress=False)
    assert not (tmp_path / "s").exists()  # refused before anything is written
    ex.check_sweep(load_experiment('[run]\nrecord = "cycles"\n').specs())


# --- the examples ------------------------------------------------------------------------------
EXAMPLE_RUNS = {
    "table1.toml": 6,
    "smoke.toml": 64,
    "gain_atlas.toml": 2028,
    "load_direction_atlas.toml": 384,
    "centre_out.toml": 6,
    "lhs_gains.toml": 200,
}


def test_every_example_is_listed():
    assert sorted(p.name for p in EXAMPLES.glob("*.toml")) == sorted(EXAMPLE_RUNS)


@pytest.mark.parametrize(("name", "runs"), sorted(EXAMPLE_RUNS.items()))
def test_examples_load_with_their_run_counts(name, runs):
    e = load_experiment(EXAMPLES / name)
    assert e.n_runs == runs and e.name == name.removesuffix(".toml")
    assert len({json.dumps(s, sort_keys=True) for s in e.specs()}) == runs  # all distinct
    build_run(e.spec(0))
    build_run(e.spec(runs - 1))


def test_example_contents():
    t1 = load_experiment(EXAMPLES / "table1.toml")
    assert {(s["controller"], s["load_kg"]) for s in t1.specs()} == {
        (c, ld) for c in ("pd", "tacit", "high_gain_pd") for ld in (0.0, 0.5)
    }
    assert {s["duration_s"] for s in t1.specs()} == {70.0}
    smoke = load_experiment(EXAMPLES / "smoke.toml")
    assert {s["duration_s"] for s in smoke.specs()} == {20.0}
    atlas = load_experiment(EXAMPLES / "gain_atlas.toml")
    k, c = atlas.sweep["grid"]["gains.k"], atlas.sweep["grid"]["gains.C"]
    assert (k[0], k[-1], c[0], c[-1]) == (5.0, 80.0, 0.02, 0.6) and 20.0 in k
    assert atlas.sweep["grid"]["load_kg"] == [0.0, 0.5, 1.0] and atlas.n_runs >= 2000
    assert {s["controller"] for s in atlas.specs()} == {"tacit"}
    ld = load_experiment(EXAMPLES / "load_direction_atlas.toml")
    loads, tilts = ld.sweep["grid"]["load_kg"], ld.sweep["grid"]["task.tilt_deg"]
    assert loads[0] == 0.0 and loads[-1] == 1.5
    assert tilts[0] == 0.0 and tilts[-1] < 180.0 and {60.0, 120.0} <= set(tilts)
    assert ld.spec(0)["gains"] == presets_gains_resolved()
    co = load_experiment(EXAMPLES / "centre_out.toml")
    assert {s["task"]["kind"] for s in co.specs()} == {"centre_out"}


def presets_gains_resolved():
    g = presets.paper_gains()
    return {"k": g.k, "A": list(g.A), "B": 0.01, "C": 0.15, "neutral_deg": [0.0, 90.0, 0.0]}


@pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")
def test_a_short_experiment_simulates():
    e = load_experiment(
        '[run]\nduration_s = 4.0\n[sweep]\ncontroller = ["pd", "tacit"]\nload_kg = [0.0, 0.5]\n'
    )
    res = tacitarm.simulate_batch([build_run(s) for s in e.specs()], record=e.run["record"])
    assert [s["status"] for s in res.status] == ["ok"] * 4
    cyc = res.cycles()
    assert len(cyc) == 4 * 2 and set(cyc["run"]) == {0, 1, 2, 3}


# --- property-based: only ParameterError, whatever the file ------------------------------------
_KEYS = sorted(
    {
        *ex.RUN_KEYS,
        *CONTROLLERS.get("tacit").keys,
        *ex._arm._SEGMENT_KEYS,
        *(k for name in TASKS.names() for k in TASKS.get(name).keys),
        "b",
        "B",
        *ex.sweep._SPEC_KEYS,
        "sample",
        "method",
        "n",
        "ranges",
        "log",
        "gains.k",
        "gains.C",
        "task.tilt_deg",
        "q0_deg.1",
        "gains.C.2",
        "segments.0.mass_kg",
        "x",
        "",
    }
)
_WORDS = [*CONTROLLERS.names(), "line", "centre_out", "curl", "matrix", "none", "paper",
          "de_leva", "custom", "mid", "lhs", "random", "cycles", "full", "every:3", "rk4",
          "native", "mujoco", "semi_implicit_euler"]  # fmt: skip
_scalars = st.one_of(
    st.booleans(),
    st.integers(-50, 50),
    st.sampled_from([2**63 - 1, -(2**63), 10**6, 10**9]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(-100, 100),
    st.sampled_from(_WORDS),
    st.text(max_size=5),
)
_values = st.recursive(
    _scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.dictionaries(st.sampled_from(_KEYS), inner, max_size=4),
    ),
    max_leaves=12,
)
_documents = st.fixed_dictionaries(
    {},
    optional={
        "run": st.dictionaries(st.sampled_from(_KEYS), _values, max_size=6),
        "sweep": st.dictionaries(st.sampled_from(_KEYS), _values, max_size=4),
        "name": _scalars,
        "junk": _scalars,
    },
)


def _toml_value(x) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        return (
            "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf") if math.isinf(x) else repr(x)
        )
    if isinstance(x, str):
        return json.dumps(x)
    if isinstance(x, list):
        return "[" + ", ".join(_toml_value(y) for y in x) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(y)}" for k, y in x.items()) + "}"


def _loads_cleanly(source) -> None:
    try:
        load_experiment(source)
    except ParameterError as exc:
        assert str(exc)  # a message, never empty


@pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")
@settings(
    max_examples=300, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(_documents)
def test_random_documents_raise_only_parameter_errors(doc):
    _loads_cleanly(doc)


@pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")
@settings(
    max_examples=200, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(_documents, st.text(max_size=20))
def test_random_toml_texts_raise_only_parameter_errors(doc, junk):
    text = "\n".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in doc.items())
    _loads_cleanly(text)
    _loads_cleanly(text + "\n" + junk)
    _loads_cleanly(junk)


def _leaf_paths(d, prefix=()):
    for k, x in d.items():
        if isinstance(x, dict) and x:
            yield from _leaf_paths(x, (*prefix, k))
        yield (*prefix, k)


_BASE = {
    **__import__("tomllib").loads(ISSUE_EXAMPLE),
    "name": "base",
}
_BASE["run"]["field"] = {"kind": "curl", "b": 1.0}
_BASE["sweep"]["sample"] = {"method": "lhs", "n": 3, "ranges": {"task.tilt_deg": [0.0, 5.0]}}
_PATHS = sorted(_leaf_paths(_BASE))


@pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")
@settings(
    max_examples=300, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(st.lists(st.tuples(st.sampled_from(_PATHS), _values), min_size=1, max_size=3))
def test_mutated_valid_documents_raise_only_parameter_errors(changes):
    doc = json.loads(json.dumps(_BASE))
    for path, value in changes:
        node = doc
        for k in path[:-1]:
            if not isinstance(node.get(k), dict):
                node[k] = {}
            node = node[k]
        node[path[-1]] = value
    _loads_cleanly(doc)


# --- what is given as a file: a BOM, a folder, a fifo, deep nesting ----------------------------
def test_a_file_with_a_byte_order_mark_is_read(tmp_path):
    f = tmp_path / "bom.toml"
    f.write_bytes(b"\xef\xbb\xbf" + b'name = "bom"\n[run]\nload_kg = 0.5\n')  # as Notepad writes
    e = load_experiment(f)
    assert e.name == "bom" and e.run["load_kg"] == 0.5
    assert load_experiment("\ufeff[run]\nload_kg = 0.5\n").digest() == e.digest()


def test_a_folder_or_a_fifo_is_named_and_never_waited_on(tmp_path, capsys):
    import os
    import threading

    from tacitarm.cli import main

    folder = tmp_path / "sweep.toml"
    folder.mkdir()
    with pytest.raises(ParameterError, match=r"sweep\.toml' is a folder, not a file"):
        load_experiment(folder)
    assert main(["sweep", str(folder), "--dry-run"]) == 2
    assert "is a folder" in capsys.readouterr().err
    if not hasattr(os, "mkfifo"):
        return
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    got: list[BaseException] = []

    def read() -> None:
        try:
            load_experiment(fifo)
        except BaseException as exc:
            got.append(exc)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    reader.join(timeout=20)
    if reader.is_alive():  # it hangs: let it go before failing
        fd = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
        os.close(fd)
        pytest.fail("reading a fifo waited for a writer")
    assert len(got) == 1 and isinstance(got[0], ParameterError)
    assert "pipe.toml' is a fifo (named pipe), not a file" in str(got[0])
    assert main(["run", str(fifo)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("tacitarm: error: experiment file") and "is a fifo" in err


def test_deep_nesting_is_a_clear_error(tmp_path):
    deep = "[run]\nlabels = { a = " + "[" * 5000 + "]" * 5000 + " }\n"
    with pytest.raises(ParameterError, match="nests tables or lists too deeply to be read"):
        load_experiment(deep)
    f = tmp_path / "deep.toml"
    f.write_text(deep)
    with pytest.raises(ParameterError, match=r"deep\.toml nests tables or lists too deeply"):
        load_experiment(f)
    # deep enough to read, too deep to be an experiment: named where, no RecursionError later
    nested = "x = " + "{ y = " * 40 + "1" + " }" * 40 + "\n"
    with pytest.raises(ParameterError, match=r"experiment: x\.y\.y.* more than 16 levels deep"):
        load_experiment(nested)
    data: dict = {}
    node = data
    for _ in range(3000):  # a mapping, as from_dict takes one
        node["run"] = {}
        node = node["run"]
    with pytest.raises(ParameterError, match="more than 16 levels deep"):
        load_experiment(data)
