"""Plot functions and the paper's figures (matplotlib, drawn headless)."""

import dataclasses
import warnings

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from conftest import layout_problems
from tacitarm import ParameterError, TacitarmWarning, TacitLearningController, simulate
from tacitarm.experiments.paper_runs import PaperRuns, run_paper
from tacitarm.metrics import cycle_metrics
from tacitarm.paper import (
    CONTROLLER_NAMES,
    PAPER_LOADS,
    START_POSTURE,
    paper_arm,
    paper_gains,
    paper_task,
    scenario,
)
from tacitarm.plots import (
    plot_cycle_metrics,
    plot_endpoint_trajectory,
    plot_feedback_integral,
    plot_feedback_integral_cycles,
    plot_joint_pair,
    plot_phase_portrait,
)
from tacitarm.reporting.figures import FIGURES, make_figures

SHORT = 6.0  # [s]: three cycles


def _run(name, duration=SHORT):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TacitarmWarning)
        return scenario(name).run(duration=duration)


@pytest.fixture(scope="module")
def short():
    return _run("tacit-0.5kg", 4.0)


@pytest.fixture(scope="module")
def small_runs():
    """A PaperRuns of short runs: every figure, quickly."""
    results, metrics = {}, {}
    for load in PAPER_LOADS:
        for ctrl in CONTROLLER_NAMES:
            res = _run(f"{ctrl}-{load:g}kg")
            results[(ctrl, load)] = res
            metrics[(ctrl, load)] = cycle_metrics(res)
    directions = [(r, cycle_metrics(r)) for r in (_run(f"tacit-direction{d}") for d in (1, 2, 3))]
    return PaperRuns(results, metrics, directions)


def _axes(n=1):
    return Figure().subplots(1, n, squeeze=False)[0]


# --- plot functions ------------------------------------------------------------------------
def test_each_plot_function_draws_on_the_given_axes(short):
    fig = Figure()
    axes = fig.subplots(2, 3)
    drawn = [
        plot_endpoint_trajectory(short, ax=axes[0, 0]),
        plot_phase_portrait(short, 1, ax=axes[0, 1]),
        plot_joint_pair(short, ax=axes[0, 2], correlation=0.5),
        plot_feedback_integral(short, 2, ax=axes[1, 0]),
        plot_feedback_integral_cycles(short, 2, ax=axes[1, 1]),
    ]
    for ax, lc in zip(axes.flat, drawn, strict=False):
        assert isinstance(lc, LineCollection) and lc in ax.collections
        assert len(lc.get_segments()) >= 2
    assert drawn[0].get_cmap().name == "jet"  # tacit learning uses jet, as the paper
    # the colour runs over the run's time
    assert drawn[0].get_clim() == (0.0, pytest.approx(short.t[-1], abs=0.02))
    m = cycle_metrics(short)
    lines = plot_cycle_metrics(m, ax=Figure().subplots(3, 1))
    assert len(lines["energy"]) == 3 and len(lines["joints"]) == 3
    np.testing.assert_allclose(lines["error"][0].get_ydata(), m.error_rms)
    total, _ff, fb = lines["energy"]
    np.testing.assert_allclose(total.get_ydata(), m.energy)
    # the total is drawn distinct from FB (which equals it for PD) and on top of it
    assert total.get_linestyle() == "--" and total.get_linewidth() > fb.get_linewidth()
    assert total.get_zorder() > fb.get_zorder()


def test_pd_uses_the_cool_map():
    res = _run("pd-0kg", 2.0)
    assert plot_endpoint_trajectory(res, ax=_axes()[0]).get_cmap().name == "cool"


def test_colour_bars_on_request(short):
    ax = _axes()[0]
    lc = plot_phase_portrait(short, 0, ax=ax, colorbar=True)
    assert lc.colorbar is not None and lc.colorbar.ax.get_ylabel() == "time [s]"


def test_neutral_posture_is_marked(short):
    ax = _axes()[0]
    plot_phase_portrait(short, 1, ax=ax)
    stars = [ln for ln in ax.lines if ln.get_marker() == "*"]
    assert len(stars) == 1 and stars[0].get_xdata()[0] == pytest.approx(90.0)
    ax = _axes()[0]
    plot_phase_portrait(short, 1, ax=ax, neutral=False)
    assert not [ln for ln in ax.lines if ln.get_marker() == "*"]
    ax = _axes()[0]
    plot_joint_pair(short, ax=ax)
    (star,) = [ln for ln in ax.lines if ln.get_marker() == "*"]
    assert (star.get_xdata()[0], star.get_ydata()[0]) == pytest.approx((0.0, 90.0))


def test_joint_names_come_from_the_arm(short):
    arm = dataclasses.replace(short.arm, joint_names=("hip", "knee", "ankle"))
    res = dataclasses.replace(short, arm=arm)
    ax = _axes()[0]
    plot_phase_portrait(res, 1, ax=ax)
    assert ax.get_xlabel() == "knee angle [deg]" and ax.get_ylabel() == "knee velocity [deg/s]"
    ax = _axes()[0]
    plot_joint_pair(res, ax=ax)
    assert ax.get_xlabel().startswith("hip") and ax.get_ylabel().startswith("knee")
    ax = _axes()[0]
    plot_feedback_integral(res, 2, ax=ax)
    assert "ankle" in ax.get_ylabel()
    axes = Figure().subplots(3, 1)
    lines = plot_cycle_metrics(cycle_metrics(res), ax=axes, joint_names=res.arm.joint_names)
    assert [ln.get_label() for ln in lines["joints"]] == ["hip", "knee", "ankle"]


def test_the_gain_C_is_read_from_the_result(short):
    twice = dataclasses.replace(
        short, controller={**short.controller, "gains": {**short.controller["gains"], "C": 0.3}}
    )
    y1 = plot_feedback_integral(short, 2, ax=_axes()[0]).get_segments()
    y2 = plot_feedback_integral(twice, 2, ax=_axes()[0]).get_segments()
    np.testing.assert_allclose(np.array(y2)[..., 1], 2.0 * np.array(y1)[..., 1])
    # and a real run with C = 0.3: the plotted term is 0.3 times the integral
    ctrl = TacitLearningController(paper_gains().replace(C=0.3))
    res = simulate(paper_arm(0.5), ctrl, paper_task(), START_POSTURE, duration=4.0)
    lc = plot_feedback_integral_cycles(res, 2, ax=_axes()[0])
    per = round(res.task.period / res.dt)
    first = lc.get_segments()[0]
    assert first[-1, 0] == pytest.approx((per - 1) * res.dt)
    assert first[-1, 1] == pytest.approx(0.3 * res.feedback_integral()[per - 1, 2])
    assert "C = 0.3" in lc.axes.get_ylabel()


def test_a_controller_without_gains_is_a_clear_error(short):
    bare = dataclasses.replace(short, controller={"kind": "custom", "learning": False})
    with pytest.raises(ParameterError, match=r"gains.*C.*custom.*gain="):
        plot_feedback_integral(bare, 2, ax=_axes()[0])
    # an explicit gain plots it anyway; the neutral mark is skipped
    lc = plot_feedback_integral(bare, 2, ax=_axes()[0], gain=0.15)
    assert len(lc.get_segments()) > 10
    ax = _axes()[0]
    plot_phase_portrait(bare, 0, ax=ax)
    assert not [ln for ln in ax.lines if ln.get_marker() == "*"]


def test_cycles_are_overlaid_against_the_time_within_the_cycle(short):
    ax = _axes()[0]
    lc = plot_feedback_integral_cycles(short, 2, ax=ax)
    segs = lc.get_segments()
    assert len(segs) == 2  # two whole 2 s cycles in 4 s
    for s in segs:
        assert s[0, 0] == 0.0 and s[-1, 0] == pytest.approx(2.0, abs=0.01)
    np.testing.assert_allclose(lc.get_array(), [1.0, 3.0])  # coloured by the cycle's time
    assert ax.get_xlim() == (0.0, 2.0)
    centred = plot_feedback_integral_cycles(short, 2, ax=_axes()[0], centred=True)
    assert abs(np.mean(centred.get_segments()[1][:, 1])) < 1e-3


@pytest.mark.parametrize("bad", ["axes", 3, [None]])
def test_bad_ax_is_a_clear_error(short, bad):
    with pytest.raises(ParameterError, match="ax must be a matplotlib Axes"):
        plot_endpoint_trajectory(short, ax=bad)
    with pytest.raises(ParameterError, match="ax must be a sequence of 3 matplotlib Axes"):
        plot_cycle_metrics(cycle_metrics(short), ax=bad)


def test_cycle_metrics_rejects_a_wrong_number_of_axes_or_names(short):
    m = cycle_metrics(short)
    with pytest.raises(ParameterError, match="sequence of 3"):
        plot_cycle_metrics(m, ax=Figure().subplots(2, 1))
    with pytest.raises(ParameterError, match="joint_names must name the 3 joints"):
        plot_cycle_metrics(m, ax=Figure().subplots(3, 1), joint_names=("a", "b"))
    with pytest.raises(ParameterError, match="joint must be in"):
        plot_phase_portrait(short, 3, ax=_axes()[0])


def test_torque_squared_energy_has_its_unit(short):
    axes = Figure().subplots(3, 1)
    plot_cycle_metrics(cycle_metrics(short, energy="torque_squared"), ax=axes)
    assert "N² m² s" in axes[1].get_ylabel() and "torque_squared" in axes[1].get_ylabel()


# --- the paper's figures ---------------------------------------------------------------------
def test_fig9_has_one_panel_per_direction_with_its_colour_bar(small_runs):
    fig = FIGURES["fig9"](small_runs)
    paths = [ax for ax in fig.axes if ax.get_xlabel() == "x [m]"]
    assert len(paths) == 3
    colour_bars = [ax for ax in fig.axes if ax.get_ylabel() == "time [s]"]
    assert len(colour_bars) == 3
    for d, ax in enumerate(paths):
        (lc,) = ax.collections
        assert lc.colorbar is not None  # its own bar
        assert f"direction {d + 1}" in ax.get_title() and "0 kg load" in ax.get_title()
        labels = ax.get_legend_handles_labels()[1]
        assert any(lab.startswith("target line") for lab in labels)
        ends = small_runs.directions[d][0].task.endpoints
        assert any(np.allclose(ln.get_xydata(), ends) for ln in ax.lines)  # its own line


def test_fig6_overlays_the_cycles(small_runs):
    fig = FIGURES["fig6"](small_runs)
    overlays = [ax for ax in fig.axes if ax.get_xlabel() == "time within the cycle [s]"]
    assert len(overlays) == 4  # PD and tacit, raw and centred
    for ax in overlays:
        (lc,) = ax.collections
        assert len(lc.get_segments()) == 3  # three 2 s cycles in 6 s
    cmaps = {ax.collections[0].get_cmap().name for ax in overlays}
    assert cmaps == {"cool", "jet"}


def test_figs_4_and_5_have_time_colour_bars_and_the_neutral_posture(small_runs):
    for name in ("fig4", "fig5"):
        fig = FIGURES[name](small_runs)
        assert [ax for ax in fig.axes if ax.get_ylabel() == "time [s]"], name
        marks = [ln for ax in fig.axes for ln in ax.lines if ln.get_marker() == "*"]
        assert len(marks) == (6 if name == "fig4" else 4)


def test_figs_7_and_8_share_their_scales(small_runs):
    f7, f8 = FIGURES["fig7"](small_runs), FIGURES["fig8"](small_runs)
    energy7 = [ax for ax in f7.axes if ax.get_ylabel().startswith("energy per cycle")]
    energy8 = [ax for ax in f8.axes if ax.get_ylabel().startswith("energy per cycle")]
    assert len(energy7) == len(energy8) == 1
    assert energy7[0].get_ylim() == energy8[0].get_ylim()
    top = max(small_runs.metrics[(c, 0.5)].energy.max() for c in ("pd", "tacit"))
    assert energy7[0].get_ylim()[1] >= top
    for a7, a8 in zip(f7.axes, f8.axes, strict=True):
        assert a7.get_ylim() == a8.get_ylim()


def test_the_layout_check_sees_overlaps_and_what_leaves_the_page():
    from tacitarm.plots._layout import panels

    fig, axes = panels(1, 2, (6.0, 3.0))
    for ax in axes[0]:
        ax.plot([0, 1], [0, 1], label="a line")
        ax.set(title="a title", xlabel="x [m]", ylabel="y [m]")
    assert layout_problems(fig) == []
    fig, axes = panels(1, 2, (6.0, 3.0), (0.5, 0.2, 0.5, 0.3, 0.0, 0.5))  # no gap: labels meet
    for ax in axes[0]:
        ax.set(ylabel="y [m]")
    assert any("overlaps" in p and "y axis" in p for p in layout_problems(fig))
    fig = Figure(figsize=(4.0, 3.0))
    ax = fig.add_axes((0.2, 0.2, 0.6, 0.6))
    ax.plot([0, 1], [0, 1], label="a legend beyond the right edge")
    ax.legend(loc="upper left", bbox_to_anchor=(1.2, 1.0))
    fig.colorbar(LineCollection([[(0, 0), (1, 1)]]), ax=ax)
    problems = layout_problems(fig)
    assert any("legend leaves the figure" in p for p in problems)
    assert any("overlaps panel 1's" in p for p in problems)  # the legend over the colour bar


@pytest.mark.parametrize("name", list(FIGURES))
def test_no_panel_overlaps_another_or_leaves_the_figure(small_runs, name):
    # the figures are laid out at fixed margins (not constrained layout): every label,
    # title, legend and colour bar must stay clear of the other panels and on the page
    assert not layout_problems(FIGURES[name](small_runs))


def test_figures_are_written(small_runs, tmp_path):
    paths = make_figures(small_runs, tmp_path, formats="png")
    assert set(paths) == set(FIGURES)
    for ps in paths.values():
        (p,) = ps
        assert p.stat().st_size > 10_000 and p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary files


def test_each_format_is_passed_explicitly(small_runs, tmp_path, monkeypatch):
    from tacitarm.reporting import figures

    monkeypatch.setattr(figures, "FIGURES", {"fig3": figures.fig3})
    seen = []
    real = Figure.savefig

    def spy(self, fname, *args, **kwargs):
        seen.append(kwargs.get("format"))
        return real(self, fname, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", spy)
    paths = make_figures(small_runs, tmp_path, formats=("png", "svg", "pdf"))
    assert seen == ["png", "svg", "pdf"]
    png, svg, pdf = paths["fig3"]
    assert [png.suffix, svg.suffix, pdf.suffix] == [".png", ".svg", ".pdf"]
    assert b"<svg" in svg.read_bytes()[:2000] and pdf.read_bytes()[:5] == b"%PDF-"


def test_an_interrupted_savefig_leaves_no_file(small_runs, tmp_path, monkeypatch):
    def broken(self, fname, *args, **kwargs):
        with open(fname, "wb") as fh:
            fh.write(b"\x89PNG partial")
        raise KeyboardInterrupt

    monkeypatch.setattr(Figure, "savefig", broken)
    with pytest.raises(KeyboardInterrupt):
        make_figures(small_runs, tmp_path, formats=("png",))
    assert list(tmp_path.iterdir()) == []


def test_make_figures_rejects_bad_options(small_runs, tmp_path):
    with pytest.raises(ParameterError, match="format must be one of"):
        make_figures(small_runs, tmp_path, formats=("jpeg",))
    (tmp_path / "afile").write_text("x")
    with pytest.raises(ParameterError, match="out_dir must be a folder"):
        make_figures(small_runs, tmp_path / "afile", formats="png")


# --- run_paper ------------------------------------------------------------------------------
def test_run_paper_applies_its_settings_to_every_run():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TacitarmWarning)
        runs = run_paper(dt=2e-3, integrator="rk4", energy="positive_work")
    every = [*runs.results.values(), *(r for r, _ in runs.directions)]
    assert len(every) == 9
    for res in every:
        assert res.dt == 2e-3 and res.settings["integrator"] == "rk4"
    metrics = [*runs.metrics.values(), *(m for _, m in runs.directions)]
    assert {m.energy_reading for m in metrics} == {"positive_work"}
    assert runs.settings == {"com": "de_leva", "energy": "positive_work", "dt": 2e-3,
                             "integrator": "rk4", "engine": "native"}  # fmt: skip


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"dt": 0.0015}, r"dt \[s\] must divide the 2 s reaching cycle.*0\.0015"),
        ({"dt": -1e-3}, r"dt \[s\] must be > 0"),
        ({"dt": "fast"}, r"dt \[s\] must be a real number"),
        ({"integrator": "euler"}, r"integrator must be one of .*'rk4'.*'euler'"),
        ({"energy": "joules"}, r"energy must be one of .*'abs_work'.*'joules'"),
        ({"engine": "bullet"}, r"engine must be one of .*'bullet'"),
        ({"com": "top"}, r"com must be one of .*'top'"),
        ({"progress": "yes"}, r"progress must be a callable"),
    ],
)
def test_run_paper_rejects_bad_settings_before_any_run(kwargs, match, monkeypatch):
    def no_run(*args, **kw):
        raise AssertionError("a run started before the settings were checked")

    monkeypatch.setattr("tacitarm.paper.setup.Scenario.run", no_run)
    with pytest.raises(ParameterError, match=match):
        run_paper(**kwargs)
