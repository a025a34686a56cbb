"""Plot functions and the paper's figures (matplotlib, drawn headless)."""

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from tacitarm.experiments.figures import FIGURES, make_figures, run_paper
from tacitarm.experiments.presets import scenario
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
