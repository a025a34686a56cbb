"""Sensitivity of Table 1 to the unstated parameters: mapping, analysis, exclusions, CLI."""

import csv
import io
import json
import math

import numpy as np
import pandas as pd
import pytest

import tacitarm
from tacitarm._validation import ParameterError
from tacitarm.arm.anthropometry import DE_LEVA
from tacitarm.cli import main
from tacitarm.experiments import sensitivity as sens
from tacitarm.experiments._sensitivity_runs import _runs_of
from tacitarm.paper import (
    CONTROLLER_NAMES,
    PAPER_INERTIAS,
    PAPER_LENGTHS,
    PAPER_LOADS,
    PAPER_MASSES,
    paper_arm,
)
from tacitarm.reporting import to_csv, to_json, to_text

SEGS = ("upper_arm", "forearm", "hand")
#: A quick analysis: 4 s runs, the 4 s cells of Table 1.
QUICK = {"duration": 4.0, "times": (4.0,)}


def _err_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("tacitarm:")]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


# --- the parameter space and its mapping onto the arm -------------------------------------------
def test_parameter_space_ranges():
    space = sens.parameter_space()
    names = [p.name for p in space]
    assert names == ["com_upper_arm", "com_forearm", "com_hand", "inertia_scale",
                     "load_radius", "damping", "armature"]  # fmt: skip
    by = {p.name: p for p in space}
    for seg in SEGS:
        r = DE_LEVA["male"][seg].com_ratio
        p = by[f"com_{seg}"]
        assert math.isclose(p.low, 0.8 * r) and math.isclose(p.high, 1.2 * r) and p.nominal == r
        assert p.high < 1.0  # the centre of mass stays on the segment
    assert (by["inertia_scale"].low, by["inertia_scale"].high) == (0.8, 1.2)
    assert (by["damping"].low, by["damping"].high) == (0.0, 0.05)
    assert (by["armature"].low, by["armature"].high) == (0.0, 1e-3)
    assert (by["load_radius"].low, by["load_radius"].high) == (0.0, 0.05)
    joint = [p.name for p in sens.parameter_space(per_joint=True)][5:]
    assert joint == ["damping_shoulder", "damping_elbow", "damping_wrist",
                     "armature_shoulder", "armature_elbow", "armature_wrist"]  # fmt: skip


@pytest.mark.parametrize("load", [0.0, 0.5])
def test_nominal_setting_is_the_paper_arm(load):
    assert sens.arm_for(sens.nominal_values(), load) == paper_arm(load)
    assert sens.arm_for(sens.nominal_values(per_joint=True), load) == paper_arm(load)


def test_each_value_builds_the_arm_it_says(rng):
    for per_joint in (False, True):
        space = sens.parameter_space(per_joint)
        for _ in range(5):
            values = {p.name: rng.uniform(p.low, p.high) for p in space}
            arm = sens.arm_for(values, 0.5)
            for i, seg in enumerate(arm.segments):
                L = PAPER_LENGTHS[i]
                assert seg.length == L
                assert math.isclose(seg.com, values[f"com_{SEGS[i]}"] * L, rel_tol=1e-12)
                assert math.isclose(seg.mass, 0.3 * PAPER_MASSES[i], rel_tol=1e-12)
                want = 0.3 * PAPER_INERTIAS[i] * values["inertia_scale"]
                assert math.isclose(seg.inertia, want, rel_tol=1e-12)
            assert math.isclose(arm.load_mass, 0.15)
            r = values["load_radius"]
            assert math.isclose(arm.load_inertia, 0.4 * 0.15 * r * r, rel_tol=1e-12)
            if per_joint:
                damp = [values[f"damping_{j}"] for j in ("shoulder", "elbow", "wrist")]
                arma = [values[f"armature_{j}"] for j in ("shoulder", "elbow", "wrist")]
            else:
                damp, arma = [values["damping"]] * 3, [values["armature"]] * 3
            np.testing.assert_allclose(arm.damping, damp, rtol=1e-12)  # not scaled
            np.testing.assert_allclose(arm.armature, 0.3 * np.array(arma), rtol=1e-12)
            assert sens.arm_for(values, 0.0).load_inertia == 0.0  # no load, no body


def test_arm_for_rejects_unknown_and_missing_keys():
    values = sens.nominal_values()
    with pytest.raises(ParameterError, match=r"unknown \['stiffness'\], missing \[\]"):
        sens.arm_for({**values, "stiffness": 1.0})
    del values["armature"]
    with pytest.raises(ParameterError, match=r"missing \['armature'\]"):
        sens.arm_for(values)
    with pytest.raises(ParameterError, match="com"):
        sens.arm_for({**sens.nominal_values(), "com_hand": 1.5})  # off the segment


def test_cells_and_their_tolerances():
    cells = sens.cells_for((10.0, 70.0))
    assert len(cells) == 2 * (2 * 3 * 2 + 2 * 2)  # times x (errors, energies, FF, FB)
    by = {c.key: c for c in cells}
    c = by["pd 0.5kg 70s energy_j"]
    assert (c.paper, c.tolerance) == (26.32, 0.10)
    assert by["tacit 0kg 10s error_rms_m"].tolerance == 0.05
    assert by["tacit 0kg 70s energy_ff_j"].tolerance is None  # reported, not in the criterion
    with pytest.raises(ParameterError, match=r"times\[0\] \[s\] must be one of Table 1's"):
        sens.cells_for((12.0,))


# --- the analysis -----------------------------------------------------------------------------
def test_zero_perturbation_reproduces_table1():
    from tacitarm.experiments.table1 import table1

    x0 = np.array([[p.nominal for p in sens.parameter_space()]])
    Y, flags = sens.evaluate(x0, times=(10.0, 70.0))
    assert (flags == "ok").all()
    rows = {(r["load_kg"], r["time_s"], r["controller"]): r for r in table1().rows}
    for j, c in enumerate(sens.cells_for((10.0, 70.0))):
        want = rows[(c.load_kg, c.time_s, c.controller)][c.quantity]
        assert math.isclose(Y[0, j], want, rel_tol=1e-9), c.key


def test_tiny_sobol_end_to_end():
    res = sens.sensitivity(samples=2, method="sobol", seed=3, settle_tol=None, **QUICK)
    D, C = 7, 16
    assert res.X.shape == (2 * (D + 2), D) and res.Y.shape == (2 * (D + 2), C)
    assert res.flags.shape == (res.X.shape[0], 6) and (res.flags == "ok").all()
    assert np.isfinite(res.Y).all() and np.isfinite(res.nominal).all()
    assert set(res.indices) == {c.key for c in res.cells}
    for c in res.cells:
        idx = res.indices[c.key]
        assert set(idx) == {p.name for p in res.parameters}
        assert set(idx["damping"]) == {"S1", "S1_conf", "ST", "ST_conf", "rank_corr"}
        assert res.excluded[c.key] == 0
    # no load, no body: the load's radius moves nothing at 0 kg
    assert res.indices["pd 0kg 4s energy_j"]["load_radius"]["ST"] == 0.0
    assert res.best is not None and res.kept.all()
    assert res.scores()[res.best] == res.scores().min()
    data = json.loads(to_json(res))
    assert data["method"] == "sobol" and data["evaluations"] == res.X.shape[0]
    assert data["best"]["values"] == res.best_values()
    assert data["best"]["closes_gap"] is res.closes_gap
    assert [c["key"] for c in data["cells"]] == [c.key for c in res.cells]
    rows = list(csv.DictReader(io.StringIO(to_csv(res))))
    assert len(rows) == res.X.shape[0]
    assert float(rows[1]["damping"]) == res.X[1, 5]
    assert float(rows[1]["pd_0.5kg_4s_energy_j"]) == res.Y[1, 9]
    text = to_text(res)
    assert "total-order Sobol index" in text and "best of the kept samples" in text
    assert "closes the gap" in text or "does NOT close the gap" in text


def test_tiny_morris_per_joint():
    res = sens.sensitivity(samples=2, method="morris", per_joint=True, settle_tol=None, **QUICK)
    D = 11
    assert res.X.shape == (2 * (D + 1), D)
    idx = res.indices["tacit 0.5kg 4s energy_j"]["damping_elbow"]
    assert set(idx) == {"mu", "mu_star", "mu_star_conf", "sigma", "rank_corr"}
    assert idx["mu_star"] > 0.0
    assert "Morris mu*" in to_text(res)


def test_unsettled_runs_are_flagged_kept_and_left_out():
    # at 4 s nothing has settled: every run is flagged, every block left out
    res = sens.sensitivity(samples=2, method="sobol", **QUICK)
    assert (res.flags == "unsettled").all()
    assert np.isfinite(res.Y).all()  # kept, with their values
    assert all(n == 2 for n in res.excluded.values())
    assert all(math.isnan(d["ST"]) for d in res.indices["tacit 0kg 4s energy_j"].values())
    assert res.best is None and not res.closes_gap
    assert "108 unsettled" in to_text(res)
    assert json.loads(to_json(res))["best"] is None


def test_a_flagged_block_is_left_out_whole():
    from SALib.analyze import sobol
    from SALib.sample import sobol as sampler

    problem = {"num_vars": 3, "names": ["a", "b", "c"], "bounds": [[0.0, 1.0]] * 3}
    X = sampler.sample(problem, 16, calc_second_order=False, seed=1)
    Y = X @ np.array([1.0, 2.0, 0.0]) + X[:, 0] * X[:, 1]
    bad = np.zeros(len(Y), bool)
    bad[5 * 5 + 2] = True  # one point of block 5 (D + 2 = 5 points per block)
    Y[6 * 5 + 1] = np.nan  # a diverged run of block 6
    idx, left_out = sens._analyse("sobol", problem, X, Y, bad, seed=0)
    assert left_out == 2
    keep = np.ones(16, bool)
    keep[[5, 6]] = False
    want = sobol.analyze(problem, Y.reshape(16, 5)[keep].ravel(), calc_second_order=False, seed=0)
    for i, name in enumerate("abc"):
        assert idx[name]["ST"] == pytest.approx(want["ST"][i])
        assert idx[name]["S1"] == pytest.approx(want["S1"][i])
    assert idx["c"]["ST"] == pytest.approx(0.0, abs=1e-12)


def test_validation_before_any_run():
    with pytest.raises(ParameterError, match=r"power of 2 for method 'sobol'.*got 6"):
        sens.sensitivity(samples=6)
    with pytest.raises(ParameterError, match="method"):
        sens.sensitivity(method="fast")
    with pytest.raises(ParameterError, match=r"times \[s\] must be <= duration 4 s, got \[10.0\]"):
        sens.sensitivity(samples=2, duration=4.0, times=(10.0,))
    with pytest.raises(ParameterError, match="X must have shape"):
        sens.evaluate(np.zeros((2, 3)))


@pytest.mark.slow
def test_seventy_second_screening_finds_the_energy_movers():
    res = sens.sensitivity(samples=4, method="morris", times=(70.0,))
    np.testing.assert_allclose(
        res.nominal, sens.evaluate(np.array([[p.nominal for p in res.parameters]]))[0][0]
    )
    # the forearm's centre of mass moves PD's energy at 0.5 kg more than the load's body does
    idx = res.indices["pd 0.5kg 70s energy_j"]
    assert idx["com_forearm"]["mu_star"] > idx["load_radius"]["mu_star"]


# --- the command line -----------------------------------------------------------------------
def test_cli_sensitivity_writes_json_and_csv(tmp_path, capsys):
    argv = ["reproduce", "sensitivity", "--samples", "2", "--duration", "4", "--times", "4",
            "--method", "morris", "--out", str(tmp_path), "--threads", "1"]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "Morris mu*" in out and "JSON written to" in out
    data = json.loads((tmp_path / "sensitivity.json").read_text())
    assert data["method"] == "morris" and data["samples"] == 2
    assert data["settings"]["times_s"] == [4.0] and data["settings"]["threads"] == 1
    rows = (tmp_path / "sensitivity.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 8
    assert not [p for p in tmp_path.iterdir() if ".tmp-" in p.name]
    assert main([*argv, "--format", "json"]) == 0
    assert json.loads(capsys.readouterr().out)["samples"] == 2


@pytest.mark.parametrize(
    ("argv", "text"),
    [
        (["--samples", "6"], "--samples must be a power of 2, >= 2 for --method sobol, got 6"),
        (["--samples", "1", "--method", "morris"], "--samples must be >= 2 for --method morris"),
        (["--times", "4,12"], "--times '4,12': each time must be one of Table 1's"),
        (["--duration", "3"], "--duration 3.0: the run's length [s] must be a whole number"),
        (["--duration", "4"], "--duration 4.0: must be >= the largest of --times (70 s)"),
        (["--threads", "0"], "--threads must be >= 1, got 0"),
        (["--seed", "-1"], "--seed must be >= 0, got -1"),
    ],
)
def test_cli_sensitivity_rejects_before_any_work(argv, text, tmp_path, capsys, monkeypatch):
    def boom(*a, **k):
        raise AssertionError("work started")

    monkeypatch.setattr(sens, "sensitivity", boom)
    assert main(["reproduce", "sensitivity", "--out", str(tmp_path / "o"), *argv]) == 2
    assert text in _err_line(capsys)
    assert not (tmp_path / "o").exists()


def test_cli_sensitivity_out_is_a_file_and_bad_method(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["reproduce", "sensitivity", "--out", str(f)]) == 2
    assert "is an existing file; --out must be a folder" in _err_line(capsys)
    assert main(["reproduce", "sensitivity", "--method", "fast"]) == 2
    assert "--method" in _err_line(capsys)


def test_cli_sensitivity_ctrl_c(tmp_path, capsys, monkeypatch):
    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(sens, "sensitivity", interrupted)
    assert main(["reproduce", "sensitivity", "--out", str(tmp_path)]) == 130
    assert capsys.readouterr().err.endswith("tacitarm: interrupted\n")
    assert not (tmp_path / "sensitivity.json").exists()


def test_cli_forcefield_wires_every_option(tmp_path, capsys, monkeypatch):
    from tacitarm.experiments import forcefield as ff

    seen = {}
    real = ff.forcefield

    def spy(controllers=("pd", "tacit"), **kwargs):
        seen.update(kwargs, controllers=controllers)
        return real(controllers, **kwargs)

    monkeypatch.setattr(ff, "forcefield", spy)
    argv = ["reproduce", "forcefield", "--controllers", "pd", "--load", "0.1", "--b", "-3",
            "--baseline", "1", "--learning", "2", "--washout", "1", "--catch-every", "0",
            "--seed", "4", "--out", str(tmp_path)]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "Force-field adaptation: curl b = -3 N s/m, 0.1 kg" in out
    assert seen["controllers"] == ("pd",)
    assert {k: seen[k] for k in ("load_kg", "b", "baseline", "learning", "washout",
                                 "catch_every", "seed", "engine")} == {
        "load_kg": 0.1, "b": -3.0, "baseline": 1, "learning": 2, "washout": 1,
        "catch_every": 0, "seed": 4, "engine": "native"}  # fmt: skip
    data = json.loads((tmp_path / "forcefield.json").read_text())
    assert data["settings"]["b"] == -3.0 and len(data["phases"]) == 4
    assert not [p for p in tmp_path.iterdir() if ".tmp-" in p.name]


@pytest.mark.parametrize(
    ("argv", "text"),
    [
        (["--controllers", "pd,lqr"], "--controllers 'pd,lqr': each must be one of"),
        (["--controllers", ","], "got none"),
        (["--baseline", "0"], "--baseline must be >= 1, got 0"),
        (["--catch-every", "-1"], "--catch-every must be >= 0"),
        (["--load", "-1"], "--load must be >= 0 [kg] and finite, got -1.0"),
        (["--b", "inf"], "--b must be a finite field strength [N s/m], got inf"),
    ],
)
def test_cli_forcefield_rejects_before_any_work(argv, text, tmp_path, capsys, monkeypatch):
    from tacitarm.experiments import forcefield as ff

    def boom(*a, **k):
        raise AssertionError("work started")

    monkeypatch.setattr(ff, "forcefield", boom)
    assert main(["reproduce", "forcefield", "--out", str(tmp_path / "o"), *argv]) == 2
    assert text in _err_line(capsys)
    assert not (tmp_path / "o").exists()


def test_a_setting_is_a_run_table_with_the_studys_bits(rng):
    """spec_for states a setting in the run description; its run gives the study's bits."""
    space = sens.parameter_space(per_joint=True)
    values = {p.name: rng.uniform(p.low, p.high) for p in space}
    spec = sens.spec_for(values, 0.5, "tacit", duration=4.0)
    assert tacitarm.RunSpec.from_toml(spec.to_toml()) == spec  # a TOML file can state it
    assert spec.to_run().arm == sens.arm_for(values, 0.5)
    study = _runs_of(np.array([[values[p.name] for p in space]]), space, 4.0)
    mine = tacitarm.simulate_batch([spec], record="cycles").cycles()
    theirs = tacitarm.simulate_batch(study, record="cycles").cycles()
    k = len(CONTROLLER_NAMES) * PAPER_LOADS.index(0.5) + CONTROLLER_NAMES.index("tacit")
    row = theirs[theirs["run"] == k].drop(columns="run").reset_index(drop=True)
    pd.testing.assert_frame_equal(mine.drop(columns="run").reset_index(drop=True), row)


def test_the_arm_keys_of_a_run_table_are_checked_by_name():
    with pytest.raises(ParameterError, match=r"run\.damping\[1\]: must be >= 0"):
        tacitarm.RunSpec(damping=[0.0, -1.0, 0.0])
    with pytest.raises(ParameterError, match=r"run\.armature: must be a number or a list of 3"):
        tacitarm.RunSpec(armature="stiff")
    with pytest.raises(ParameterError, match=r"run\.joint_names: does not apply to arm = 'paper'"):
        tacitarm.RunSpec(joint_names=["a", "b", "c"])
    # zero terms leave the table (and its digest) as it was
    assert tacitarm.RunSpec(damping=0.0, armature=[0.0] * 3) == tacitarm.RunSpec()
    arm = tacitarm.RunSpec(damping=0.02, armature=1e-3, load_inertia_kg_m2=1e-4).to_run().arm
    assert arm.damping == (0.02,) * 3  # as stated
    assert arm.armature == pytest.approx((0.3e-3,) * 3, rel=1e-15)  # times mass_scale
    assert arm.load_inertia == pytest.approx(0.3e-4, rel=1e-15)
