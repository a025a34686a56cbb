"""The cerebellar patient: the impairment scale on short runs, its measures and its figures."""

from __future__ import annotations

import dataclasses
import json
import warnings

import numpy as np
import pytest

import tacitarm
from conftest import layout_problems
from tacitarm.experiments.cerebellar import (
    DEFAULT_LEVELS,
    PER_CYCLE,
    CerebellarResult,
    cerebellar,
    hand_path_measures,
)
from tacitarm.paper import setup as P
from tacitarm.plots import bastian
from tacitarm.reporting import to_json, to_text


@pytest.fixture(scope="module")
def short():
    return cerebellar(levels=(1.0, 0.5, 0.0), duration=10.0)


def test_default_levels():
    assert DEFAULT_LEVELS[0] == 1.0 and DEFAULT_LEVELS[-1] == 0.0 and len(DEFAULT_LEVELS) == 11


def test_short_scale(short):
    assert isinstance(short, CerebellarResult) and len(short) == 3
    assert [r["controller"] for r in short.rows] == ["tacit", "tacit", "pd"]
    assert [r["C_per_s"] for r in short.rows] == pytest.approx([0.15, 0.075, 0.0])
    for k in PER_CYCLE:
        assert short.cycles[k].shape == (3, 5)
    np.testing.assert_allclose(short.t_end, [2, 4, 6, 8, 10])
    assert short.paths.shape == (3, 2000, 2) and short.torques["net"].shape == (3, 2000, 3)
    patient = short.rows[short.index(0.0)]
    assert patient["share_ff"] == 0.0 and patient["ff_mean_shoulder_nm"] == 0.0
    healthy = short.rows[short.index(1.0)]
    assert healthy["error_rms_m"] < patient["error_rms_m"]
    assert healthy["ff_mean_shoulder_nm"] > 0.0  # the integral holds the arm up
    assert all(r["status"] in ("ok", "unsettled") for r in short.rows)
    with pytest.raises(tacitarm.ParameterError, match="level"):
        short.index(0.3)


def test_patient_is_feedback_only(short):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tacitarm.TacitarmWarning)
        pd = tacitarm.simulate(
            P.paper_arm(0.5),
            P.make_controller("pd"),
            P.paper_task(),
            P.START_POSTURE,
            duration=10.0,
        )
    m = tacitarm.cycle_metrics(pd)
    np.testing.assert_array_equal(short.cycles["error_rms"][2], m.error_rms)
    np.testing.assert_array_equal(short.cycles["correlation"][2], m.correlation)


def test_json_and_text(short):
    doc = json.loads(to_json(short))
    assert set(doc) == {"settings", "rows", "cycles"}
    assert len(doc["rows"]) == 3 and doc["settings"]["duration_s"] == 10.0
    assert doc["cycles"]["t_end_s"] == [2.0, 4.0, 6.0, 8.0, 10.0]
    for key in ("path_deviation", "muscle_vs_interaction_corr_elbow", "ff_mean_shoulder_nm"):
        assert key in doc["rows"][0]
    text = to_text(short)
    assert "cerebellar patient" in text and text.count("\n") >= 6


def test_hand_path_of_a_perfect_tracker(short):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tacitarm.TacitarmWarning)
        r = tacitarm.simulate(
            P.paper_arm(0.5),
            P.make_controller("pd"),
            P.paper_task(),
            P.START_POSTURE,
            duration=4.0,
        )
    perfect = dataclasses.replace(r, endpoint=np.array(r.target))
    hp = hand_path_measures(perfect)
    np.testing.assert_allclose(hp["path_deviation"], 0.0, atol=1e-9)
    np.testing.assert_allclose(hp["path_length_ratio"], 1.0, atol=1e-12)
    np.testing.assert_allclose(hp["path_straightness"], 1.0, atol=1e-12)
    ends = sorted(map(tuple, np.round(hp["line"], 6)))
    assert ends == [(0.25, -0.5), (0.35, -0.1)]
    # a hand displaced off the line by 2 cm: deviation 2 cm / line length
    off = dataclasses.replace(r, endpoint=np.array(r.target) + np.array([0.0, 0.02]))
    length = np.hypot(0.1, 0.4)
    normal_offset = 0.02 * 0.1 / length
    np.testing.assert_allclose(
        hand_path_measures(off)["path_deviation"], normal_offset / length, rtol=1e-6
    )


def test_bad_arguments():
    with pytest.raises(tacitarm.ParameterError, match="levels"):
        cerebellar(levels=(1.5,), duration=2.0)
    with pytest.raises(tacitarm.ParameterError, match="distinct"):
        cerebellar(levels=(1.0, 1.0), duration=2.0)
    with pytest.raises(tacitarm.ParameterError, match="whole cycle"):
        cerebellar(levels=(1.0,), duration=1.0)


def test_plots_return_what_they_drew(short):
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    fig = Figure()
    ax = fig.subplots()
    assert isinstance(bastian.plot_impairment(short, "path_deviation", ax), Line2D)
    line = bastian.plot_impairment(short, "interaction_rms_J_nm", ax, joint="elbow")
    assert len(line.get_xdata()) == 3
    with pytest.raises(tacitarm.ParameterError, match="joint"):
        bastian.plot_impairment(short, "interaction_rms_J_nm", ax)
    assert len(bastian.plot_impairment_paths(short, ax)) == 4
    assert len(bastian.plot_impairment_cycles(short, "correlation", ax)) == 3
    axes = Figure().subplots(2, 2)
    drawn = bastian.plot_cerebellar_torques(short, ax=axes)
    assert set(drawn) == {(1.0, "shoulder"), (1.0, "elbow"), (0.0, "shoulder"), (0.0, "elbow")}
    assert set(drawn[(1.0, "elbow")]) == {"net", "interaction", "gravity", "muscle", "feedforward"}


@pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")
def test_bastian_torques_of_runs():
    from matplotlib.figure import Figure

    runs = {
        name: tacitarm.simulate(
            P.paper_arm(0.5),
            P.make_controller(name),
            P.paper_task(),
            P.START_POSTURE,
            duration=2.0,
        )
        for name in ("pd", "tacit")
    }
    axes = Figure().subplots(2, 2)
    drawn = bastian.plot_bastian_torques(runs, ax=axes)
    assert set(drawn) == {
        ("pd", "shoulder"),
        ("pd", "elbow"),
        ("tacit", "shoulder"),
        ("tacit", "elbow"),
    }
    assert len(drawn[("tacit", "shoulder")]["net"].get_xdata()) == 2000
    with pytest.raises(tacitarm.ParameterError, match="Axes"):
        bastian.plot_bastian_torques(runs, ax=axes[0])


@pytest.mark.parametrize("name", list(bastian.CEREBELLAR_FIGURES))
def test_no_panel_overlaps_another_or_leaves_the_figure(short, name):
    assert not layout_problems(bastian.CEREBELLAR_FIGURES[name](short))


def test_make_figures(short, tmp_path):
    paths = bastian.make_cerebellar_figures(
        short, tmp_path / "figs", formats=("png", "pdf"), dpi=40
    )
    assert set(paths) == set(bastian.CEREBELLAR_FIGURES)
    for files in paths.values():
        assert [p.suffix for p in files] == [".png", ".pdf"]
        assert all(p.stat().st_size > 0 for p in files)
    assert not [p for p in (tmp_path / "figs").iterdir() if ".tmp-" in p.name]
    with pytest.raises(tacitarm.ParameterError, match="format"):
        bastian.make_cerebellar_figures(short, tmp_path, formats=("gif",))


@pytest.mark.slow
def test_full_scale_follows_the_paper_in_coordination_and_error():
    res = cerebellar()
    assert len(res) == 11
    err = np.array([r["error_rms_m"] for r in res.rows])
    assert np.all(np.diff(err) > 0)  # levels run from 1 down to 0: error grows with impairment
    healthy, patient = res.rows[0], res.rows[-1]
    assert healthy["correlation"] > 0.7 and patient["correlation"] < 0.0
    assert healthy["se_angle_explained"] > patient["se_angle_explained"]
    # the learned feedforward holds the arm against gravity (its mean) ...
    assert healthy["ff_mean_shoulder_nm"] == pytest.approx(
        healthy["gravity_hold_shoulder_nm"], rel=0.05
    )
    # ... and carries little of the interaction torque's oscillation
    assert healthy["ff_oscillation_rms_shoulder_nm"] < 0.1 * healthy["interaction_rms_shoulder_nm"]
