"""The contrast experiment: PD, tacit learning and feedback-error learning (a) and (b)."""

import json
import sys

import numpy as np
import pytest
from matplotlib.figure import Figure

import tacitarm as ta
from conftest import layout_problems
from tacitarm.experiments.contrasts import (
    CONTRAST_CONTROLLERS,
    Contrasts,
    contrasts,
    learning_cycles,
    optimal_desired,
)
from tacitarm.plots.contrasts import (
    contrast_figure,
    make_contrast_figures,
    plot_contrast_energy,
    plot_contrast_error,
    plot_contrast_fb_share,
)
from tacitarm.reporting import to_json, to_text

#: The keys of Table 1's JSON (tacitarm.experiments.table1.tabulate).
TABLE1_KEYS = {
    "load_kg", "time_s", "controller", "error_rms_m", "energy_j", "energy_ff_j", "energy_fb_j",
    "share_ff", "share_fb", "error_var_m", "energy_var_j", "energy_ff_var_j", "energy_fb_var_j",
    "correlation", "paper_error_rms_m", "paper_energy_j", "paper_energy_ff_j",
    "paper_energy_fb_j", "paper_error_var_m", "paper_energy_var_j", "paper_energy_ff_var_j",
    "paper_energy_fb_var_j",
}  # fmt: skip


@pytest.fixture(scope="module")
def short():
    """6 s of PD, tacit and FEL (a) at both loads (no optimisation: fast)."""
    return contrasts(duration=6.0, controllers=("pd", "tacit", "fel_ik"))


def test_short_run_rows_and_json_keys(short):
    assert isinstance(short, Contrasts)
    assert short.controllers == ("pd", "tacit", "fel_ik")
    assert [(r["controller"], r["load_kg"]) for r in short.rows] == [
        (c, ld) for ld in (0.0, 0.5) for c in ("pd", "tacit", "fel_ik")
    ]
    data = json.loads(to_json(short))
    assert len(data) == 6
    for obj in data:
        assert set(obj) >= TABLE1_KEYS
        assert {"cycles_to_learn", "error_first_m", "per_cycle", "health"} <= set(obj)
        assert obj["time_s"] == 6.0 and len(obj["per_cycle"]["error_rms_m"]) == 3
        assert obj["paper_error_rms_m"] is None  # the paper has no row at 6 s
    pd = short.row("pd", 0.5)
    assert pd["share_fb"] == pytest.approx(1.0) and pd["energy_ff_j"] == 0.0
    # FEL learns: its error falls within three cycles, below PD's
    fel = short.row("fel_ik", 0.5)
    assert fel["error_rms_m"] < 0.5 * fel["error_first_m"]
    assert fel["error_rms_m"] < pd["error_rms_m"]
    assert isinstance(short.row("tacit", 0.5)["health"], dict)  # kept, not issued


def test_text_table(short):
    text = to_text(short)
    for label in ("PD (eq. 1)", "tacit learning (eq. 2)", "FEL (a)", "0.5 kg", "null-space"):
        assert label in text


def test_fel_b_is_skipped_with_a_note_without_casadi(monkeypatch):
    monkeypatch.setitem(sys.modules, "casadi", None)  # import casadi raises ImportError
    out = contrasts(loads=(0.5,), duration=2.0, controllers=("pd", "fel_optimal"))
    assert out.controllers == ("pd",)
    assert any("casadi" in n for n in out.notes)
    assert "casadi" in to_text(out)


def test_learning_cycles():
    e = np.array([1.0, 0.5, 0.2, 0.12, 0.11, 0.1])
    got = learning_cycles(e)
    # 10 % of the way from 1.0 to 0.1 is 0.19 above the final: cycle 4 on
    assert got == {"cycles_to_learn": 4, "cycles_within_10pct": 5}
    assert learning_cycles(np.full(4, 0.3)) == {"cycles_to_learn": 1, "cycles_within_10pct": 1}
    assert learning_cycles(np.array([])) == {"cycles_to_learn": None, "cycles_within_10pct": None}
    assert learning_cycles([1.0, 2.0, 0.5])["cycles_to_learn"] == 3


def test_figures(short, tmp_path):
    fig = Figure()
    ax = fig.subplots()
    lines = plot_contrast_error(short, 0.5, ax=ax)
    assert lines[0].get_label() == "PD (eq. 1)" and len(lines) == 3
    assert len(plot_contrast_energy(short, 0.0, ax=ax)) == 3
    assert len(plot_contrast_fb_share(short, 0.0, ax=ax)) == 3
    assert not layout_problems(contrast_figure(short))
    assert [p.name for p in make_contrast_figures(short, tmp_path / "png")] == ["contrasts.png"]
    paths = make_contrast_figures(short, tmp_path / "figs", formats=("png", "pdf"))
    assert [p.name for p in paths] == ["contrasts.png", "contrasts.pdf"]
    assert all(p.stat().st_size > 1000 for p in paths)
    assert not list((tmp_path / "figs").glob(".*"))  # no temporary files left
    with pytest.raises(ta.ParameterError, match="load_kg"):
        plot_contrast_error(short, 1.0, ax=ax)
    with pytest.raises(ta.ParameterError, match="format"):
        make_contrast_figures(short, tmp_path, formats=("gif",))


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"loads": ()}, "at least one load"),
        ({"loads": (-1.0,)}, "load"),
        ({"duration": 1.0}, "at least one cycle"),
        ({"controllers": ("high_gain_pd",)}, "controller must be one of"),
        ({"energy": "calories"}, "energy"),
        ({"fel_gains": {"eta": 1.0}}, "FELGains"),
        ({"progress": 3}, "progress"),
    ],
)
def test_bad_input(kw, match):
    with pytest.raises(ta.ParameterError, match=match):
        contrasts(**{"duration": 2.0, "controllers": ("pd",), **kw})


def test_optimal_desired_rejects_other_objects():
    with pytest.raises(ta.ParameterError, match="OptimalSolution"):
        optimal_desired(object())


@pytest.mark.slow
def test_fel_b_short():
    pytest.importorskip("casadi")
    out = contrasts(loads=(0.5,), duration=10.0, controllers=("fel_optimal",))
    r = out.row("fel_optimal", 0.5)
    assert r["error_rms_m"] < 0.5 * r["error_first_m"]
    assert "fel_optimal 0.5 kg" in out.settings["desired"]


@pytest.mark.slow
def test_the_full_contrast():
    pytest.importorskip("casadi")
    out = contrasts()
    assert out.controllers == CONTRAST_CONTROLLERS
    for load in (0.0, 0.5):
        pd, tacit = out.row("pd", load), out.row("tacit", load)
        fa, fb = out.row("fel_ik", load), out.row("fel_optimal", load)
        assert tacit["time_s"] == 70.0 and tacit["paper_error_rms_m"] is not None
        # given a desired joint trajectory, FEL tracks far better than tacit learning ...
        assert fa["error_rms_m"] < 0.1 * tacit["error_rms_m"]
        assert fb["error_rms_m"] < 0.1 * tacit["error_rms_m"]
        # ... learns faster, and with the optimum as its plan spends less energy
        assert fa["cycles_to_learn"] < tacit["cycles_to_learn"]
        assert fb["energy_j"] < min(fa["energy_j"], tacit["energy_j"])
        assert pd["error_rms_m"] > tacit["error_rms_m"]
