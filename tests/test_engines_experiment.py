"""``tacitarm reproduce engines``: Table 1's six 70 s runs on native, MuJoCo and ODE.

The reduced grid (native and the paper's ODE setting at 1 ms, ODE's quick
stepper at 10 ms) runs once for this file: 18 runs of 70 s, a few seconds
once the compiled loops are cached.
"""

import dataclasses
import json
import math

import pytest

from tacitarm import ParameterError
from tacitarm.cli import main
from tacitarm.engines.ode import _lib
from tacitarm.experiments import engines as ex
from tacitarm.experiments.table1 import Table1
from tacitarm.reporting import to_json, to_text

try:
    _lib.load()
except ParameterError as _exc:  # pragma: no cover - depends on the machine
    pytest.skip(
        f"the ODE shared library is not installed (apt install libode8): {_exc}",
        allow_module_level=True,
    )


@pytest.fixture(scope="module")
def quick():
    return ex.engines(quick=True, threads=2)


def _cells(result, label):
    return {(r["controller"], r["load_kg"]): r for r in result.setting_rows(label)}


def test_ode_cross_validates_native_on_table1(quick):
    """The six Table 1 runs (70 s) on ODE (dWorldStep, ODE's defaults) and native, dt 1 ms.

    Measured: every last-cycle energy within 0.023 % (tacit 0.5 kg: 25.725 J
    ODE, 25.731 J native) and every last-cycle RMS error within 0.025 %; the
    two engines integrate the same plant with different first-order steps
    (maximal against joint coordinates). Bands: 0.1 % for both.
    """
    ode, native = _cells(quick, ex.PAPER_SETTING), _cells(quick, "native 1 ms")
    assert set(ode) == set(native) and len(ode) == 6
    for key, a in ode.items():
        b = native[key]
        assert a["status"] == b["status"] == "ok", key
        assert a["energy_j"] == pytest.approx(b["energy_j"], rel=1e-3), key
        assert a["error_rms_m"] == pytest.approx(b["error_rms_m"], rel=1e-3), key
    assert quick.agreement(ex.PAPER_SETTING) < 1e-3


def test_the_paper_setting_does_not_give_the_papers_energies(quick):
    """ODE at the paper's settings: PD at 0.5 kg 19.51 J against the paper's 26.32 J (-25.9 %)."""
    rows = _cells(quick, ex.PAPER_SETTING)
    pd = rows[("pd", 0.5)]
    assert pd["paper_energy_j"] == 26.32 and pd["energy_j"] == pytest.approx(19.51, abs=0.02)
    assert quick.worst_deviation(ex.PAPER_SETTING) == pytest.approx(0.259, abs=0.003)
    # the paper's setting is what the claim reads: ODE's world stepper at its defaults, 1 ms
    assert {
        (r["stepper"], r["erp"], r["cfm"], r["inertia"], r["dt_s"]) for r in rows.values()
    } == {("world", 0.2, 1e-10, "given", 1e-3)}


def test_rows_tables_and_outputs(quick):
    assert quick.labels() == [s.label for s in ex.QUICK_GRID]
    assert len(quick.rows) == 6 * len(ex.QUICK_GRID)
    assert all(r["status"] == "ok" for r in quick.rows)
    # Table 1's own tabulation of each complete setting
    assert set(quick.tables) == set(quick.labels())
    assert all(isinstance(t, Table1) for t in quick.tables.values())
    doc = json.loads(to_json(quick))
    assert doc["paper_setting"] == ex.PAPER_SETTING and len(doc["rows"]) == len(quick.rows)
    assert set(doc["worst_deviation"]) == set(quick.labels())
    text = to_text(quick)
    assert "paper (Table 1)" in text and "26.32" in text and "19.51 (0.74)" in text
    assert "largest deviation from the paper's energies is 25.88 %" in text
    assert "'ode world 1 ms' against 'native 1 ms': largest difference 0.02 %" in text
    with pytest.raises(ParameterError, match="setting must be one of"):
        quick.setting_rows("ode world 2 ms")


def test_a_missing_library_is_skipped_with_its_reason(monkeypatch, tmp_path):
    monkeypatch.setattr(_lib, "_lib", None)
    monkeypatch.setenv(_lib.ENV_VAR, str(tmp_path / "no-libode.so"))
    out = ex.engines([ex.FULL_GRID[4]])
    assert {r["status"] for r in out.rows} == {"skipped"} and len(out.rows) == 6
    assert "apt install libode8" in out.rows[0]["reason"]
    assert out.rows[0]["energy_j"] is None and out.rows[0]["paper_energy_j"] == 15.06
    text = to_text(out)
    assert "ode world 1 ms: skipped: engine 'ode' needs the Open Dynamics Engine" in text
    assert math.isinf(out.worst_deviation(ex.PAPER_SETTING))


def test_a_diverged_run_is_marked_not_printed(monkeypatch):
    real = ex.simulate_batch

    def one_diverges(runs, **kw):
        batch = real(runs, **kw)
        status = list(batch.status)
        status[1] = {**status[1], "status": "diverged", "t_stop_s": 12.5,
                     "reason": "its speed exceeded max_speed = 1000 rad/s"}  # fmt: skip
        return dataclasses.replace(batch, status=tuple(status))

    monkeypatch.setattr(ex, "simulate_batch", one_diverges)
    out = ex.engines([ex.FULL_GRID[0]])
    row = out.setting_rows("native 1 ms")[1]
    assert row["status"] == "diverged" and row["energy_j"] is None and row["t_stop_s"] == 12.5
    assert "native 1 ms" not in out.tables  # Table 1 needs all six
    text = to_text(out)
    assert "diverged 12.5 s" in text and "tacit 0 kg: diverged at 12.5 s (its speed" in text
    line = next(x for x in text.splitlines() if x.startswith("native 1 ms"))
    assert line.split()[-1] == "-"  # no worst deviation with a run missing


def test_a_refused_step_is_marked_refused(monkeypatch):
    def refuse(runs, **kw):
        raise ParameterError("runs[0]: dt 0.01 s is unstable (test)")

    monkeypatch.setattr(ex, "simulate_batch", refuse)
    out = ex.engines([ex.FULL_GRID[2]])
    assert {r["status"] for r in out.rows} == {"refused"}
    assert "native 10 ms: refused: runs[0]: dt 0.01 s is unstable (test)" in to_text(out)


def test_grid_labels_are_unique():
    assert len({s.label for s in ex.FULL_GRID}) == len(ex.FULL_GRID) == 15
    with pytest.raises(ParameterError, match="each label once"):
        ex.engines([ex.FULL_GRID[0], ex.FULL_GRID[0]])
    # the grid the issue asks for: both steppers at 1, 5 and 10 ms, ERP and CFM loose and stiff,
    # inertia as given and from geometry
    ode = [s.describe() for s in ex.FULL_GRID if s.engine == "ode"]
    assert {(d["stepper"], d["dt_s"]) for d in ode} >= {
        (st, dt) for st in ("world", "quick") for dt in (1e-3, 5e-3, 1e-2)
    }
    assert {d["erp"] for d in ode} == {0.2, ex.LOOSE["erp"], ex.STIFF["erp"]}
    assert {d["cfm"] for d in ode} == {1e-10, ex.LOOSE["cfm"], ex.STIFF["cfm"]}
    assert {d["inertia"] for d in ode} == {"given", "geometry"}


def test_cli(quick, monkeypatch, capsys):
    calls = []

    def fake(**kw):
        calls.append(kw)
        return quick

    monkeypatch.setattr(ex, "engines", fake)
    assert main(["reproduce", "engines", "--quick", "--format", "json", "--threads", "2"]) == 0
    assert calls == [{"quick": True, "threads": 2, "progress": calls[0]["progress"]}]
    assert json.loads(capsys.readouterr().out)["paper_setting"] == ex.PAPER_SETTING
    assert main(["reproduce", "engines", "--quick"]) == 0
    assert "Table 1's six runs on each engine" in capsys.readouterr().out
    assert main(["reproduce", "engines", "--threads", "0"]) == 2
