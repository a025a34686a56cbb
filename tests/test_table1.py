"""The paper's Table 1 within stated bands."""

import json

import numpy as np
import pytest

from tacitarm.cli import main
from tacitarm.experiments.table1 import table1
from tacitarm.paper import published as paper
from tacitarm.reporting import to_text


@pytest.fixture(scope="module")
def tab():
    return table1()


def test_error_cells_within_bands(tab):
    for r in tab.rows:
        band = 0.20 if r["time_s"] == 4.0 else 0.10
        ratio = r["error_rms_m"] / r["paper_error_rms_m"]
        assert abs(ratio - 1.0) <= band, r


def test_tacit_shares_at_70s(tab):
    for load in (0.0, 0.5):
        (row,) = [
            r
            for r in tab.rows
            if r["load_kg"] == load and r["time_s"] == 70.0 and r["controller"] == "tacit"
        ]
        assert 0.08 <= row["share_fb"] <= 0.20
        assert row["share_ff"] > 0.90


def test_tacit_learns_pd_does_not(tab):
    for load in (0.0, 0.5):
        tacit = tab.metrics[("tacit", load)].error_rms
        pd = tab.metrics[("pd", load)].error_rms
        # tacit: error at 70 s below a third of the first cycle's, and falling
        assert tacit[-1] < tacit[0] / 3
        t = np.array([tacit[tab.metrics[("tacit", load)].at(x)] for x in paper.TABLE1_TIMES])
        assert np.all(np.diff(t) < 0)
        # PD: flat after the transient, within 2 %
        assert np.ptp(pd[4:]) < 0.02 * pd[4:].mean()


def test_cli_json_and_csv(tmp_path, capsys):
    assert main(["reproduce", "table1", "--format", "json", "--out", str(tmp_path)]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 2 * 6 * 3
    keys = {
        "load_kg",
        "time_s",
        "controller",
        "error_rms_m",
        "energy_j",
        "energy_ff_j",
        "energy_fb_j",
        "paper_error_rms_m",
        "paper_energy_j",
    }
    for r in rows:
        assert keys <= set(r)
        assert r["controller"] in ("pd", "tacit", "high_gain_pd")
        assert (r["energy_ff_j"] is None) == (r["controller"] != "tacit")
    csv = (tmp_path / "table1.csv").read_text().splitlines()
    assert len(csv) == 1 + 36 and csv[0].startswith("load_kg,time_s,controller")


def test_cli_text_layout(tmp_path, capsys):
    assert main(["reproduce", "table1", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "0 kg" in out and "0.5 kg" in out and out.count("paper") >= 12
    assert "FF share" in out


def test_cli_bad_input_is_a_clear_error(tmp_path, capsys):
    assert main(["reproduce", "table1", "--dt", "-1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "dt [s] must be > 0" in err and "Traceback" not in err
    assert main(["reproduce", "table1", "--com", "left", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tacitarm: error: argument --com: invalid choice: 'left'")
    assert "'de_leva', 'mid'" in err


def test_tabulate_matches_table1(tab):
    """``reproduce all`` tabulates the figures' runs: the same table as ``table1()``."""
    from tacitarm.experiments.paper_runs import run_paper
    from tacitarm.experiments.table1 import tabulate

    runs = run_paper()
    again = tabulate(runs.metrics, tab.settings)
    assert again.rows == tab.rows
    assert to_text(again) == to_text(tab)


def test_tabulate_names_missing_runs(tab):
    from tacitarm import ParameterError
    from tacitarm.experiments.table1 import tabulate

    metrics = dict(tab.metrics)
    del metrics[("pd", 0.5)]
    with pytest.raises(ParameterError, match=r"missing \[\('pd', 0.5\)\]"):
        tabulate(metrics, tab.settings)
