"""The stability atlas: a quick grid end to end, the experiment object, the plot functions."""

import math

import matplotlib
import numpy as np
import pandas as pd
import pytest

from tacitarm import ParameterError
from tacitarm.experiments.atlas import (
    GAIN_C,
    GAIN_K,
    GAIN_LOADS,
    AtlasExperiment,
    confusion,
    direction_experiment,
    gain_experiment,
)
from tacitarm.plots.atlas import class_map, metric_map, radius_map
from tacitarm.reporting.atlas import run_atlas

matplotlib.use("Agg")


def test_full_gain_grid_has_at_least_2000_runs_and_the_paper_k():
    assert len(GAIN_K) * len(GAIN_C) * len(GAIN_LOADS) >= 2000
    assert min(GAIN_K) == 5.0 and max(GAIN_K) == 80.0 and 20.0 in GAIN_K
    assert math.isclose(min(GAIN_C), 0.02) and math.isclose(max(GAIN_C), 0.6)
    exp = gain_experiment()
    assert len(exp.specs()) == 2 * len(GAIN_K) * len(GAIN_C) * len(GAIN_LOADS)  # with twins
    d = direction_experiment()
    tilts = sorted({s["task.tilt_deg"] for s in d.specs()})
    assert tilts[-1] - tilts[0] == 180.0
    assert max(s["load_kg"] for s in d.specs()) == 1.5


def test_experiment_object_is_consistent():
    exp = gain_experiment(quick=True)
    specs = exp.specs()
    for i in (0, 5, len(specs) - 1):
        sv = exp.swept_values(i)
        assert all(specs[i][k] == val for k, val in sv.items())
    assert AtlasExperiment.from_dict(exp.to_dict()).digest() == exp.digest()
    twin = exp.build_run({**specs[1]})
    base = exp.build_run({**specs[0]})
    assert specs[1]["twin"] == 1 and twin.q0[0] - base.q0[0] == pytest.approx(1e-9)
    with pytest.raises(ParameterError, match="atlas keys"):
        AtlasExperiment("x", {"gains.K": (1.0,)}, {})


@pytest.fixture(scope="module")
def quick_atlas(tmp_path_factory):
    out = tmp_path_factory.mktemp("atlas")
    return run_atlas(out, quick=True, progress=False, threads=2)


def test_quick_atlas_writes_stores_tables_figures_and_report(quick_atlas):
    s = quick_atlas
    assert s.report.is_file() and "stability atlas" in s.report.read_text()
    text = s.report.read_text()
    assert "Floquet" in text and "<table" in text
    for name in ("gain", "direction"):
        assert (s.out_dir / name / "runs.parquet").is_file()
        t = pd.read_parquet(s.tables[name])
        assert {"class", "reason", "rho", "orbit", "error_rms_m"} <= set(t.columns)
        assert (
            t["class"].isin(["converged", "slow", "unsettled", "out_of_reach", "diverged"]).all()
        )
        assert t["floquet"].all()  # quick: Floquet on every cell
    assert all(p.is_file() for p in s.figures)
    assert not list(s.out_dir.glob(".*tmp-*"))
    # the confusion table counts every Floquet cell once
    t = pd.read_parquet(s.tables["gain"])
    assert sum(sum(r.values()) for r in confusion(t).values()) == len(t)


def test_quick_atlas_resumes_without_rerunning(quick_atlas, tmp_path):
    s2 = run_atlas(quick_atlas.out_dir, quick=True, progress=False, floquet=False)
    assert s2.timings["gain sweep"] < 5.0
    t1 = pd.read_parquet(quick_atlas.tables["gain"])
    t2 = pd.read_parquet(s2.tables["gain"])
    assert (t1["class"] == t2["class"]).all()


def test_plot_functions_take_ax_and_return_what_they_drew():
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3)
    x, y = [10.0, 20.0, 40.0], [0.05, 0.15, 0.4]
    z = np.arange(9.0).reshape(3, 3)
    out = metric_map(x, y, z, ax=axes[0], log_values=True)
    assert out["mesh"] is not None and out["mark"] is not None
    cls = np.array([["converged", "slow", "unsettled"]] * 3)
    out = class_map(x, y, cls, ax=axes[1])
    assert out["legend"] is not None
    rho = np.array([[0.5, 0.9, 1.5]] * 3)
    out = radius_map(x, y, rho, ax=axes[2], closed=np.ones((3, 3), bool))
    assert out["contour"] is not None
    with pytest.raises(ParameterError, match="shape"):
        metric_map(x, y, np.zeros((2, 3)), ax=axes[0])
    with pytest.raises(ParameterError, match="classes must be among"):
        class_map(x, y, np.array([["nope"] * 3] * 3), ax=axes[1])
    plt.close(fig)


def test_floquet_findings_call_only_radii_below_one_stable():
    # a slow run beside a closed orbit of radius > 1 is not "stable but slow"
    from tacitarm.reporting._atlas_html import _floquet_text

    t = pd.DataFrame(
        {
            "floquet": [True] * 4,
            "orbit": [True, True, True, False],
            "rho": [0.8, 0.95, 2.35, np.nan],
            "class": ["converged", "slow", "slow", "unsettled"],
            "n_cycles": [35] * 4,
            "h_agreement": [1e-8, 1e-8, 1e-8, np.nan],
            "gains.k": [20.0] * 4,
            "gains.C": [0.15] * 4,
            "load_kg": [0.0, 0.5, 1.0, 1.0],
        }
    )
    lines, html_text = _floquet_text("gain atlas", t, ("gains.k", "gains.C", "load_kg"))
    text = "\n".join(lines)
    assert "agrees with the class in 3 of 4" in text  # the stable slow run disagrees
    assert "1 slow run has a stable orbit (radius 0.95)" in text
    assert "1 slow run has a closed but unstable orbit (radius 2.35)" in text
    assert "stable but slow" not in text.split("unstable orbit")[1]
    assert "<table" in html_text


def test_direction_findings_say_never_where_nothing_converges():
    from tacitarm.reporting._atlas_html import _direction_findings

    t = pd.DataFrame(
        {
            "task.tilt_deg": [0.0] * 3 + [60.0] * 3 + [-20.0] * 3,
            "load_kg": [0.0, 0.5, 1.0] * 3,
            "class": [
                *("converged", "out_of_reach", "converged"),
                *("slow", "unsettled", "unsettled"),
                *("slow", "converged", "converged"),
            ],
        }
    )
    lines = dict(zip((-20.0, 0.0, 60.0), _direction_findings(t), strict=True))
    assert lines[60.0] == "tilt +60 deg: never converges, at any load from 0 to 1 kg"
    assert lines[0.0] == (
        "tilt +0 deg: converges up to 0 kg, first fails at 0.5 kg (out_of_reach); "
        "converges again at 1 kg"
    )
    assert lines[-20.0] == (
        "tilt -20 deg: fails at 0 kg (slow), the lightest load tried; converges again at 0.5, 1 kg"
    )
