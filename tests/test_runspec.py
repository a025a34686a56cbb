"""RunSpec: the one description of a run, its round trips, and the runs it builds."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import tacitarm
from tacitarm import ParameterError, RunSpec
from tacitarm.spec import build_run, load_experiment, resolve_run

RICH = {
    "controller": "tacit",
    "load_kg": 0.5,
    "gains": {"k": 25.0, "C": [0.1, 0.2, 0.3]},
    "task": {"kind": "centre_out", "n_trials": 4, "radius_m": 0.08},
    "field": {"kind": "curl", "b": 3.0},
    "duration_s": 8.0,
    "record": "every:4",
    "delay_s": 0.01,
    "motor_noise": 0.05,
    "seed": 7,
    "labels": {"study": "round trip", "block": 2},
}


@pytest.mark.parametrize(
    "table",
    [{}, RICH, {"arm": "de_leva", "n_links": 4, "body_mass_kg": 60.0, "controller": "pd"},
     {"arm": "custom", "segments": [
         {"length_m": 0.3, "mass_kg": 1.0, "com_m": 0.15, "inertia_kg_m2": 0.01},
         {"length_m": 0.25, "mass_kg": 0.8, "com_m": 0.1, "inertia_kg_m2": 0.005, "name": "f"},
     ]}],
)  # fmt: skip
def test_round_trips_are_exact(table):
    spec = RunSpec(table)
    assert RunSpec.from_dict(spec.to_dict()) == spec
    assert RunSpec.from_toml(spec.to_toml()) == spec
    assert RunSpec.from_toml(spec.to_toml()).to_dict() == spec.to_dict()
    assert pickle.loads(pickle.dumps(spec)) == spec
    assert hash(RunSpec(spec.to_dict())) == hash(spec)
    assert spec.digest() == RunSpec(spec.to_dict()).digest()
    # the table is what an experiment file resolves to
    assert spec.to_dict() == resolve_run(table)


def test_frozen_and_copies_out():
    spec = RunSpec(RICH)
    with pytest.raises(AttributeError, match="frozen"):
        spec.load_kg = 1.0
    g = spec.gains
    g["k"] = 99.0
    assert spec.gains["k"] == 25.0
    with pytest.raises(AttributeError, match="no key 'loadkg'"):
        _ = spec.loadkg


def test_replace_merges_tables_and_restarts_a_new_part():
    spec = RunSpec(RICH)
    k30 = spec.replace(gains={"k": 30.0})
    assert k30.gains["k"] == 30.0 and k30.gains["C"] == [0.1, 0.2, 0.3]
    line = spec.replace(task={"kind": "line", "tilt_deg": 30.0})
    assert line.task["kind"] == "line" and line.task["tilt_deg"] == 30.0
    pd = spec.replace(controller="pd")
    assert pd.gains == RunSpec(controller="pd").gains
    with pytest.raises(ParameterError, match=r"no key 'load'.*did you mean"):
        spec.replace(load=1.0)
    with pytest.raises(ParameterError, match=r"run\.gains\.k: must be >= 0"):
        spec.replace(gains={"k": -1.0})


def test_bad_keys_name_the_path():
    with pytest.raises(ParameterError, match=r"run\.delay_s: must be a whole number of steps"):
        RunSpec(delay_s=0.0015)
    with pytest.raises(ParameterError, match=r"run\.labels\.x: must be a string or a number"):
        RunSpec(labels={"x": [1]})
    with pytest.raises(ParameterError, match=r"run\.motor_noise: must be >= 0"):
        RunSpec(motor_noise=-0.1)
    with pytest.raises(ParameterError, match="a run spec is one run"):
        RunSpec.from_toml('[run]\n[sweep]\n"gains.k" = [10.0, 20.0]\n')


def test_describe_is_the_command_lines_line():
    assert RunSpec(controller="pd", duration_s=10.0).describe() == (
        "pd (k 20 N/m); paper arm, load 0 kg (times 0.3); line tilted 0 deg at 0.5 Hz; 10 s"
    )
    text = RunSpec(RICH).describe()
    assert text.startswith("tacit (k 25 N/m, C [0.1, 0.2, 0.3] 1/s); paper arm, load 0.5 kg")
    assert "centre-out, 8 targets at 0.08 m, 4 trials, curl field b 3 N s/m; 8 s" in text


def test_the_run_it_builds_carries_every_setting():
    spec = RunSpec(RICH)
    run = spec.to_run()
    assert run.delay == 0.01 and run.motor_noise == 0.05 and run.seed == 7
    assert run.meta == {"study": "round trip", "block": 2, "controller_name": "tacit"}
    assert run.controller.gains.k == 25.0 and run.field is not None
    assert run.duration == 8.0 and run.dt == 1e-3
    assert build_run(spec.to_dict()).seed == 7


def test_simulate_takes_a_spec_and_gives_the_same_bits():
    spec = RunSpec(controller="tacit", load_kg=0.5, duration_s=4.0, motor_noise=0.02, seed=3)
    a = tacitarm.simulate(spec)
    run = spec.to_run()
    b = tacitarm.simulate(
        run.arm, run.controller, run.task, run.q0, duration=4.0,
        motor_noise=0.02, seed=3,
    )  # fmt: skip
    np.testing.assert_array_equal(a.q, b.q)
    assert a.t.shape[0] == 4000
    batch = tacitarm.simulate_batch([spec, spec.replace(seed=4)], record="full")
    np.testing.assert_array_equal(batch.results[0].q, a.q)
    assert not np.array_equal(batch.results[1].q, a.q)
    with pytest.raises(ParameterError, match="takes its settings from the spec"):
        tacitarm.simulate(spec, duration=2.0)
    with pytest.raises(ParameterError, match="simulate needs controller"):
        tacitarm.simulate(tacitarm.paper_arm())


def test_an_experiment_file_and_a_spec_agree():
    exp = load_experiment('[run]\ncontroller = "pd"\nload_kg = 0.5\n')
    assert RunSpec(exp.spec(0)) == RunSpec(controller="pd", load_kg=0.5)
    # the optional keys stay out of a table that does not give them: old digests hold
    assert "delay_s" not in exp.spec(0) and "labels" not in exp.spec(0)


@pytest.mark.parametrize("name", tacitarm.paper.scenario_names())
def test_a_scenario_is_a_run_table_bit_for_bit(name):
    sc = tacitarm.scenario(name).with_changes(duration=2.0)
    spec = RunSpec(sc.to_table())
    assert spec.labels == {"scenario": sc.name} and spec.controller == sc.controller
    a = tacitarm.simulate(spec)
    b = sc.run()
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.tau_ff, b.tau_ff)
    assert a.meta == b.meta


def test_a_scenario_with_another_arm_has_no_table():
    import dataclasses

    sc = dataclasses.replace(tacitarm.scenario("pd-0kg"), arm=tacitarm.paper_arm(0.2))
    with pytest.raises(ParameterError, match="arm other than the paper's"):
        sc.to_table()


def test_a_file_run_reports_its_health_as_the_scenario_does(tmp_path, capsys):
    """``run FILE.toml`` and ``run SCENARIO`` are one path: same run, same warnings, same table."""
    import warnings

    from tacitarm.cli import main

    sc = tacitarm.scenario("tacit-0.5kg").with_changes(load_kg=1.0, duration=20.0)
    path = tmp_path / "heavy.toml"
    path.write_text(RunSpec(sc.to_table()).to_toml())
    outputs = []
    for argv in (["run", "tacit-0.5kg", "--load", "1.0", "--duration", "20"], ["run", str(path)]):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            assert main(argv) == 0
        outputs.append(
            (sorted(str(w.message) for w in caught), capsys.readouterr().out.split("\n", 1)[1])
        )
    assert outputs[0] == outputs[1]
    assert any("strayed" in m or "turned" in m for m in outputs[0][0])


def test_the_atlas_runs_are_run_specs_with_the_old_bits():
    """The atlas builds each run as a RunSpec; the runs are those it built by hand before."""
    import math

    from tacitarm.experiments import atlas
    from tacitarm.paper import START_POSTURE, make_controller, paper_arm, paper_gains, paper_task

    def by_hand(s):  # the atlas's own builder before it used the run description
        gains = paper_gains().replace(k=s["gains.k"], C=s["gains.C"])
        task = paper_task().tilted_deg(s["task.tilt_deg"]) if s["task.tilt_deg"] else paper_task()
        q0 = list(START_POSTURE)
        q0[0] += atlas.TWIN_DQ * s["twin"]
        return tacitarm.Run(
            paper_arm(s["load_kg"]), make_controller("tacit", gains), task, tuple(q0),
            s["duration_s"],
        )  # fmt: skip

    specs = [
        {"gains.k": 30.0, "gains.C": 0.4, "load_kg": 1.0, "task.tilt_deg": -30.0, "twin": 1,
         "duration_s": 4.0},
        {"gains.k": 20.0, "gains.C": 0.15, "load_kg": 0.5, "task.tilt_deg": 0.0, "twin": 0,
         "duration_s": 4.0},
    ]  # fmt: skip
    assert atlas.atlas_run_spec(specs[0]).q0_deg[0] == math.degrees(atlas.TWIN_DQ)
    a = tacitarm.simulate_batch([by_hand(s) for s in specs], record="full")
    b = tacitarm.simulate_batch([atlas.build_atlas_run(s) for s in specs], record="full")
    for x, y in zip(a.results, b.results, strict=True):
        np.testing.assert_array_equal(x.q, y.q)
        np.testing.assert_array_equal(x.tau_ff, y.tau_ff)


def test_replace_restarts_what_depends_on_a_changed_choice():
    spec = RunSpec(gains={"k": 30.0})
    de_leva = spec.replace(arm="de_leva", n_links=4)
    assert de_leva.mass_scale == 1.0 and de_leva == RunSpec(
        arm="de_leva", n_links=4, gains={"k": 30.0}
    )
    seg = {"length_m": 0.3, "mass_kg": 1.0, "com_m": 0.15, "inertia_kg_m2": 0.01}
    two = spec.replace(arm="custom", segments=[seg, seg])
    assert two.q0_deg == [0.0, 90.0] and two.gains["k"] == 30.0 and two.gains["A"] == [0.0, 0.05]
    centre = spec.replace(task={"kind": "centre_out"})
    assert centre.duration_s == RunSpec(task={"kind": "centre_out"}).duration_s == 96.0
    kept = spec.replace(task={"kind": "centre_out"}, duration_s=10.0)
    assert kept.duration_s == 10.0


def test_different_runs_never_read_alike():
    base = RunSpec(controller="pd", duration_s=10.0)
    texts = {
        base.describe(),
        base.replace(dt_s=5e-4).describe(),
        base.replace(integrator="rk4").describe(),
        base.replace(engine="mujoco").describe(),
        base.replace(delay_s=0.01).describe(),
        base.replace(motor_noise=0.05, seed=2).describe(),
    }
    assert len(texts) == 6
    assert (
        base.replace(dt_s=5e-4, engine="mujoco")
        .describe()
        .endswith("; 10 s, dt 0.0005 s, engine mujoco")
    )
