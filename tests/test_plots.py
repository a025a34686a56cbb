"""Figures, report and animation (matplotlib, drawn headless)."""

import html

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from tacitarm.cli import main
from tacitarm.experiments.claims import check_claims
from tacitarm.experiments.figures import FIGURES, make_figures, run_paper
from tacitarm.experiments.presets import scenario
from tacitarm.experiments.report import write_report
from tacitarm.metrics import cycle_metrics
from tacitarm.plots import (
    plot_cycle_metrics,
    plot_endpoint_trajectory,
    plot_feedback_integral,
    plot_joint_pair,
    plot_phase_portrait,
)


@pytest.fixture(scope="module")
def short():
    return scenario("tacit-0.5kg").run(duration=4.0)


@pytest.fixture(scope="module")
def runs():
    return run_paper()


def test_each_plot_function_draws_on_the_given_axes(short):
    fig = Figure()
    axes = fig.subplots(2, 3)
    drawn = [
        plot_endpoint_trajectory(short, ax=axes[0, 0]),
        plot_phase_portrait(short, 1, ax=axes[0, 1]),
        plot_joint_pair(short, ax=axes[0, 2], correlation=0.5),
        plot_feedback_integral(short, 2, ax=axes[1, 0]),
    ]
    for ax, lc in zip(axes.flat, drawn, strict=False):
        assert isinstance(lc, LineCollection) and lc in ax.collections
        assert len(lc.get_segments()) > 10
    assert drawn[0].get_cmap().name == "jet"  # tacit learning uses jet, as the paper
    # the colour runs over the run's time
    assert drawn[0].get_clim() == (0.0, pytest.approx(short.t[-1], abs=0.02))
    lines = plot_cycle_metrics(cycle_metrics(short), axes[1, :])
    assert len(lines["energy"]) == 3 and len(lines["joints"]) == 3
    np.testing.assert_allclose(lines["error"][0].get_ydata(), cycle_metrics(short).error_rms)


def test_pd_uses_the_cool_map():
    res = scenario("pd-0kg").run(duration=2.0)
    assert plot_endpoint_trajectory(res, ax=Figure().subplots()).get_cmap().name == "cool"


def test_figures_are_written(runs, tmp_path):
    paths = make_figures(runs, tmp_path, formats=("png",))
    assert set(paths) == set(FIGURES)
    for ps in paths.values():
        for p in ps:
            assert p.exists() and p.stat().st_size > 10_000
            assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_report_names_every_claim_and_its_number(runs, tmp_path):
    paths = make_figures(runs, tmp_path, formats=("png",))
    claims = check_claims(runs.metrics, [m for _, m in runs.directions])
    assert len(claims) == 9
    report = write_report(tmp_path / "report.html", table1_text="T1", table2_text=None,
                          figures=paths, claims=claims, settings={})  # fmt: skip
    text = report.read_text()
    for c in claims:
        assert html.escape(c.text) in text and html.escape(c.ours) in text
    assert text.count("data:image/png;base64,") == len(FIGURES)
    # the verdicts are computed: the FB share at 0 kg is about 11 %, within 4 points of 12 %
    assert claims[0].reproduced


def test_animation_gif(short, tmp_path):
    path = short.save(tmp_path / "run.npz")
    out = tmp_path / "arm.gif"
    assert main(["animate", "--result", str(path), "--out", str(out), "--stop", "1",
                 "--fps", "5"]) == 0  # fmt: skip
    assert out.stat().st_size > 1000 and out.read_bytes()[:3] == b"GIF"


def test_animation_rejects_bad_window(short, tmp_path, capsys):
    path = short.save(tmp_path / "run.npz")
    assert main(["animate", "--result", str(path), "--out", str(tmp_path / "a.gif"),
                 "--start", "3", "--stop", "2"]) == 2  # fmt: skip
    assert "start and stop [s]" in capsys.readouterr().err


def test_mp4_without_ffmpeg_is_a_clear_error(short, tmp_path):
    import shutil

    from tacitarm import ParameterError
    from tacitarm.plots.animation import animate_arm

    if shutil.which("ffmpeg") is not None:
        out = animate_arm(short, tmp_path / "arm.mp4", stop=1.0, fps=5)
        assert out.stat().st_size > 1000
    else:
        with pytest.raises(ParameterError, match="needs ffmpeg"):
            animate_arm(short, tmp_path / "arm.mp4", stop=1.0)
