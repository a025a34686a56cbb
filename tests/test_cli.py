"""The command line: every option applied or rejected, clear errors, no broken files."""

import io
import json
import math
import os
import re
from pathlib import Path

import pytest

from tacitarm import cli
from tacitarm._progress import Progress
from tacitarm.cli import main
from tacitarm.cli._parser import join_negative_values
from tacitarm.metrics.cycles import ENERGY_READINGS
from tacitarm.reporting import reproduce, to_csv
from tacitarm.result import SimulationResult


def _err_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("tacitarm:")]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def test_version(capsys):
    from tacitarm import __version__

    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"tacitarm {__version__}"


def test_scenarios_describes_each(capsys):
    from tacitarm.paper import scenario_names

    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert len(out) == len(scenario_names())
    by = {line.split()[0]: line for line in out}
    assert "tacit (k 20 N/m, C 0.15 1/s)" in by["tacit-0.5kg"]
    assert "load 0.5 kg" in by["tacit-0.5kg"] and "70 s" in by["tacit-0.5kg"]
    assert "high_gain_pd (k 80 N/m)" in by["high_gain_pd-0kg"]
    assert "tilted 60 deg" in by["tacit-direction2"]


def test_run_applies_every_change_and_prints_each_cycle(tmp_path, capsys):
    save = tmp_path / "sub" / "r.npz"
    save.parent.mkdir()  # --save makes no folder (audit 21: it once made them even at /)
    args = ["run", "tacit-0.5kg", "--duration", "6", "--load", "0.2", "--k", "25", "--C", "0.2",
            "--tilt", "-5", "--save", str(save)]  # fmt: skip
    assert main(args) == 0
    out = capsys.readouterr().out
    rows = [r for r in (ln.split() for ln in out.splitlines()) if len(r) == 7 and r[0].isdigit()]
    assert [r[0] for r in rows] == ["2", "4", "6"]  # every cycle, not only the last
    assert "FF share" in out and "FB share" in out and "error [m]" in out
    res = SimulationResult.load(save)
    assert math.isclose(res.arm.load_mass, 0.3 * 0.2)
    assert math.isclose(res.task.tilt, math.radians(-5.0))
    assert res.controller["gains"]["k"] == 25.0
    assert res.controller["gains"]["C"] == [0.2, 0.2, 0.2]
    assert math.isclose(len(res.t) * res.dt, 6.0)


def test_run_controller_and_csv(capsys):
    assert main(["run", "tacit-0kg", "--controller", "high_gain_pd", "--duration", "4",
                 "--format", "csv"]) == 0  # fmt: skip
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "t_end_s,error_rms_m,energy_j,energy_ff_j,energy_fb_j,share_ff,share_fb"
    assert len(lines) == 3
    # high-gain PD learns nothing: no feedforward energy
    assert all(float(ln.split(",")[3]) == 0.0 for ln in lines[1:])


def test_run_rejects_C_for_feedback(capsys):
    assert main(["run", "pd-0kg", "--C", "0.2", "--duration", "2"]) == 2
    line = _err_line(capsys)
    assert line.startswith("tacitarm: error: --C 0.2:") and "'pd'" in line
    for argv, text in ((["--load", "-1"], "--load must be >= 0 [kg], got -1.0"),
                       (["--k", "0"], "--k must be > 0 [N/m], got 0.0"),
                       (["--tilt", "nan"], "--tilt must be a finite angle")):  # fmt: skip
        assert main(["run", "tacit-0kg", "--duration", "2", *argv]) == 2
        assert text in _err_line(capsys)


@pytest.mark.parametrize("argv", [["--dt", "-1e-3"], ["--dt=-1e-3"]])
def test_negative_dt_either_spelling(argv, tmp_path, capsys):
    """argparse once answered "expected one argument" to ``--dt -1e-3``."""
    assert main(["reproduce", "table1", "--out", str(tmp_path), *argv]) == 2
    assert _err_line(capsys) == (
        "tacitarm: error: --dt -0.001: the step dt [s] must be > 0 and finite"
    )


def test_negative_values_are_joined():
    opts = {"--dt", "--tilt"}
    assert join_negative_values(["run", "x", "--tilt", "-5", "-v"], opts) == [
        "run", "x", "--tilt=-5", "-v",
    ]  # fmt: skip
    assert join_negative_values(["--dt", "-1e-3"], opts) == ["--dt=-1e-3"]
    assert join_negative_values(["-v", "-1"], opts) == ["-v", "-1"]
    assert join_negative_values(["--", "--dt", "-1"], opts) == ["--", "--dt", "-1"]


def test_negative_tilt_is_a_value(capsys):
    assert main(["run", "pd-0kg", "--duration", "2", "--tilt", "-10"]) == 0
    assert "tilted -10 deg" in capsys.readouterr().out


def test_dt_not_dividing_the_cycle_names_dt(tmp_path, capsys):
    """``--dt 0.0015`` once blamed "duration ... got 70.0"."""
    for argv in (["reproduce", "table1", "--out", str(tmp_path)], ["run", "pd-0kg"],
                 ["reproduce", "figures", "--out", str(tmp_path)]):  # fmt: skip
        assert main([*argv, "--dt", "0.0015"]) == 2
        line = _err_line(capsys)
        assert line.startswith("tacitarm: error: --dt 0.0015: the 2 s reaching cycle")
        assert "duration" not in line


def test_duration_must_be_whole_steps(capsys):
    assert main(["run", "pd-0kg", "--duration", "3.0005", "--dt", "0.001"]) == 2
    assert "--duration 3.0005" in _err_line(capsys)
    assert main(["run", "pd-0kg", "--duration", "1"]) == 2
    assert "at least one 2 s reaching cycle" in _err_line(capsys)


@pytest.mark.parametrize("what", ["table1", "table2", "figures", "all"])
def test_out_that_is_a_file_is_refused_before_any_work(what, tmp_path, capsys, monkeypatch):
    from tacitarm.experiments import paper_runs, table1

    def boom(*a, **k):
        raise AssertionError("work started")

    monkeypatch.setattr(table1, "table1", boom)
    monkeypatch.setattr(paper_runs, "run_paper", boom)
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["reproduce", what, "--out", str(f)]) == 2
    assert (
        _err_line(capsys)
        == f"tacitarm: error: --out {str(f)!r} is an existing file; --out must be a folder"
    )


@pytest.mark.parametrize(
    "argv",
    [
        ["reproduce", "figures", "--format", "csv"],
        ["reproduce", "table1", "--intervals", "10"],
        ["reproduce", "table1", "--formats", "png"],
        ["reproduce", "all", "--format", "json"],
        ["scenarios", "--dt", "0.001"],
        ["animate", "--scenario", "pd-0kg", "--dt", "0.002"],
    ],
)
def test_inapplicable_options_are_rejected(argv, capsys):
    assert main(argv) == 2
    line = _err_line(capsys)
    assert line.startswith("tacitarm: error: unrecognized arguments:")
    assert "--help" in line


def test_bad_choices_and_formats(tmp_path, capsys):
    assert main(["reproduce", "table1", "--energy", "joules"]) == 2
    line = _err_line(capsys)
    assert "--energy" in line and all(r in line for r in ENERGY_READINGS)
    assert main(["reproduce", "figures", "--formats", "png,bmp", "--out", str(tmp_path)]) == 2
    assert "--formats 'png,bmp'" in _err_line(capsys)
    assert main(["run", "pd-0kg", "--controller", "lqr"]) == 2
    assert "--controller" in _err_line(capsys)


def test_energy_choices_in_help(capsys):
    assert main(["reproduce", "table1", "--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    for reading in ENERGY_READINGS:
        assert reading in out


def test_figures_applies_every_option(tmp_path, monkeypatch, capsys):
    """``reproduce figures`` once ignored --dt, --integrator, --energy."""
    from tacitarm.experiments import paper_runs
    from tacitarm.reporting import figures

    seen = {}

    def run_paper(**kw):
        seen["run"] = kw
        return "runs"

    def make_figures(runs, out, **kw):
        seen["make"] = (runs, out, kw)
        return {"fig3": [out / "fig3.svg"]}

    monkeypatch.setattr(paper_runs, "run_paper", run_paper)
    monkeypatch.setattr(figures, "make_figures", make_figures)
    argv = ["reproduce", "figures", "--dt", "0.002", "--integrator", "rk4", "--energy",
            "net_work", "--com", "mid", "--formats", "svg", "--out", str(tmp_path)]  # fmt: skip
    assert main(argv) == 0
    kw = dict(seen["run"])
    kw.pop("progress")
    assert kw == {"engine": "native", "integrator": "rk4", "dt": 0.002, "com": "mid",
                  "energy": "net_work"}  # fmt: skip
    assert seen["make"][1] == tmp_path / "figures" and seen["make"][2]["formats"] == ("svg",)


def test_all_applies_dt_everywhere_and_names_what_is_missing(tmp_path, monkeypatch, capsys):
    """``reproduce all`` once applied --dt to Table 1 only; a failure leaves no report."""
    pytest.importorskip("casadi")
    from tacitarm.experiments import paper_runs, table2

    real_run_paper = paper_runs.run_paper
    seen = {}

    def run_paper(**kw):
        seen["run"] = kw
        return real_run_paper(**kw)

    def failing_table2(settings, **kw):
        seen["table2"] = (settings, kw)
        raise RuntimeError("no optimal control found (test)")

    monkeypatch.setattr(paper_runs, "run_paper", run_paper)
    monkeypatch.setattr(table2, "table2", failing_table2)
    (tmp_path / "report.html").write_text("stale")
    argv = ["reproduce", "all", "--out", str(tmp_path), "--dt", "0.0005", "--energy",
            "positive_work", "--intervals", "20", "--cost", "torque_squared"]  # fmt: skip
    assert main(argv) == 2
    line = _err_line(capsys)
    assert "no optimal control found (test)" in line
    assert line.endswith(
        f"no report was written; missing: table2.json, table2.csv, figures, contrasts.json, "
        f"cerebellar.json, engines.json, claims.json, report.html (in {tmp_path})"
    )
    assert seen["run"]["dt"] == 0.0005 and seen["run"]["energy"] == "positive_work"
    settings, kw = seen["table2"]
    assert settings.n_intervals == 20 and settings.cost == "torque_squared"
    assert kw["dt"] == 0.0005 and kw["energy"] == "positive_work"
    assert not (tmp_path / "report.html").exists()  # the stale report is gone too
    assert (tmp_path / "table1.csv").exists()


def test_all_interrupted_exits_130_without_a_report(tmp_path, monkeypatch, capsys):
    from tacitarm.experiments import contrasts
    from tacitarm.reporting import figures

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    # Ctrl-C comes to the main thread: here while the contrasts run, the figures being
    # drawn beside them (stopped, and not counted as written)
    monkeypatch.setattr(figures, "make_figures", lambda runs, out, **kw: {})
    monkeypatch.setattr(contrasts, "contrasts", interrupted)
    monkeypatch.setattr(reproduce, "casadi_missing", lambda: "casadi removed (test)")
    assert main(["reproduce", "all", "--out", str(tmp_path)]) == 130
    err = capsys.readouterr().err
    last = err.splitlines()[-1]
    assert last == (
        f"tacitarm: interrupted; no report was written; missing: figures, contrasts.json, "
        f"cerebellar.json, engines.json, claims.json, report.html (in {tmp_path})"
    )
    assert "Traceback" not in err and "\r" not in err
    assert not (tmp_path / "report.html").exists() and not (tmp_path / "claims.json").exists()
    assert not [p for p in tmp_path.rglob("*") if ".tmp-" in p.name]


def test_ctrl_c_anywhere_is_one_line(monkeypatch, capsys):
    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli.scenarios, "command", interrupted)
    assert main(["scenarios"]) == 130
    assert capsys.readouterr().err == "tacitarm: interrupted\n"


def test_internal_error_is_one_line(monkeypatch, capsys):
    def broken(args):
        raise ZeroDivisionError("boom")

    monkeypatch.setattr(cli.scenarios, "command", broken)
    assert main(["scenarios"]) == 2
    assert _err_line(capsys) == (
        "tacitarm: error: internal error ZeroDivisionError: boom (run with -v for the traceback)"
    )


def test_save_and_out_that_are_folders(tmp_path, capsys):
    assert main(["run", "pd-0kg", "--duration", "2", "--save", str(tmp_path)]) == 2
    assert "--save" in _err_line(capsys)
    assert main(["animate", "--scenario", "pd-0kg", "--out", str(tmp_path)]) == 2
    assert "is a folder" in _err_line(capsys)
    assert main(["animate", "--scenario", "pd-0kg", "--out", str(tmp_path / "a.png")]) == 2
    assert ".gif or .mp4" in _err_line(capsys)


def test_animate_caps_frames_before_simulating(monkeypatch, capsys):
    from tacitarm.paper import setup as presets

    def boom(*a, **k):
        raise AssertionError("simulated")

    monkeypatch.setattr(presets, "scenario", boom)
    assert main(["animate", "--scenario", "pd-0kg", "--stop", "60", "--fps", "60"]) == 2
    line = _err_line(capsys)
    assert "3600 frames" in line and "cap of 2000" in line


# --- output targets, checked before any work ---------------------------------------------------
def _no_simulation(monkeypatch):
    from tacitarm.cli import animate as cli_animate
    from tacitarm.cli import run as cli_run
    from tacitarm.experiments import paper_runs, table1

    def boom(*a, **k):
        raise AssertionError("work started")

    monkeypatch.setattr(cli_run, "simulate", boom)
    monkeypatch.setattr(cli_animate, "scenario", boom)
    monkeypatch.setattr(table1, "table1", boom)
    monkeypatch.setattr(paper_runs, "run_paper", boom)


_UNWRITABLE = "/proc/tacitarm-cannot-be-made"  # even root cannot make a folder in /proc


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "pd-0kg", "--duration", "2", "--save", ""],
         "--save '': give a file name"),
        (["run", "pd-0kg", "--duration", "2", "--save", "/proc/r.npz"],
         "--save '/proc/r.npz': cannot write in '/proc'"),
        (["run", "pd-0kg", "--duration", "2", "--save", "{tmp}/file/r.npz"],
         "'{tmp}/file' is a file, not a folder"),
        (["run", "pd-0kg", "--duration", "2", "--save", "{tmp}/" + "n" * 300 + ".npz"],
         "bytes a name may have here"),
        (["reproduce", "table1", "--out", ""], "--out '': give a folder"),
        (["reproduce", "table1", "--out", _UNWRITABLE],
         f"--out '{_UNWRITABLE}': cannot write in '/proc'"),
        (["reproduce", "figures", "--out", "{tmp}/file/sub/deeper"],
         "--out '{tmp}/file/sub/deeper': '{tmp}/file' is not a folder"),
        (["animate", "--scenario", "pd-0kg", "--out", ""], "--out '': give a file name"),
        (["animate", "--scenario", "pd-0kg", "--out", f"{_UNWRITABLE}/a.gif"],
         "cannot write in '/proc'"),
    ],
)  # fmt: skip
def test_output_targets_are_checked_before_any_work(argv, message, tmp_path, monkeypatch, capsys):
    if not Path("/proc").is_dir() and "/proc" in " ".join(argv):
        pytest.skip("no /proc here")
    _no_simulation(monkeypatch)
    (tmp_path / "file").write_text("x")
    argv = [a.format(tmp=tmp_path) for a in argv]
    assert main(argv) == 2
    line = _err_line(capsys)
    assert line.startswith("tacitarm: error: ")
    assert message.format(tmp=tmp_path) in line


@pytest.mark.parametrize(
    ("save", "message"),
    [
        ("/dev/null", "--save '/dev/null': the name must end in .npz"),
        ("{tmp}/x.txt", "--save '{tmp}/x.txt': the name must end in .npz (the result is an "
         ".npz file), got the suffix '.txt'"),
        ("{tmp}/result", "got no suffix"),
        ("{tmp}/r.NPZ", "got the suffix '.NPZ'"),
        ("{tmp}/manifest.json", "the name must end in .npz"),
        ("{tmp}/nonexistent_dir/sub/x.npz",
         "--save '{tmp}/nonexistent_dir/sub/x.npz': the folder '{tmp}/nonexistent_dir/sub' "
         "does not exist; make it first"),
        ("{tmp}/fifo.npz", "--save '{tmp}/fifo.npz' exists and is not a regular file"),
    ],
)  # fmt: skip
def test_save_is_a_new_or_regular_npz_file_in_a_folder_that_exists(
    save, message, tmp_path, monkeypatch, capsys
):
    # audit 21: /dev/null became /dev/null.npz, x.txt became x.txt.npz, and missing folders
    # were made (even at the root)
    _no_simulation(monkeypatch)
    os.mkfifo(tmp_path / "fifo.npz")
    argv = ["run", "pd-0kg", "--duration", "2", "--save", save.format(tmp=tmp_path)]
    assert main(argv) == 2
    assert message.format(tmp=tmp_path) in _err_line(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fifo.npz"]  # nothing made


def test_save_replaces_an_existing_result_under_its_own_name(tmp_path, capsys):
    save = tmp_path / "r.npz"
    save.write_bytes(b"an older result")
    assert main(["run", "pd-0kg", "--duration", "2", "--save", str(save)]) == 0
    assert capsys.readouterr().out.strip().endswith(f"result saved to {save}")
    assert SimulationResult.load(save).t.shape == (2000,)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.npz"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--duration", "5e6"], "--duration 5e+06 with --dt 0.001 is 5,000,000,000 steps, more "
         "than the 1,000,000,000 a 'tacitarm run' takes (at least "),
        (["--dt", "1e-9"], "--duration 70 with --dt 1e-09 is 70,000,000,000 steps"),
        (["--dt", "1e-9"], "shorten --duration or raise --dt"),
        (["--duration", "1.0001e6"], "1,000,100,000 steps"),
    ],
)  # fmt: skip
def test_run_refuses_too_many_steps_naming_duration_and_dt(argv, message, monkeypatch, capsys):
    # audit 21: 5e9 steps started without a word (some 30 min); --dt 1e-9 was refused as
    # 'run.duration_s' only
    _no_simulation(monkeypatch)
    assert main(["run", "tacit-0kg", *argv]) == 2
    line = _err_line(capsys)
    assert message in line
    assert re.search(r"\(at least [\d.]+ (s|min|h) at the cost model's \d+ ns a step", line)


def test_run_file_refuses_too_many_steps_naming_its_fields(tmp_path, monkeypatch, capsys):
    _no_simulation(monkeypatch)
    path = tmp_path / "long.toml"
    path.write_text("[run]\nduration_s = 2e6\n")
    assert main(["run", str(path)]) == 2
    line = _err_line(capsys)
    assert f"run.duration_s 2e+06 with run.dt_s 0.001 (in {str(path)!r}) is 2,000,000,000 " in line
    assert "shorten run.duration_s or raise run.dt_s" in line


def test_run_help_states_the_step_limit(capsys):
    assert main(["run", "--help"]) == 0
    assert "at most 1e+09 steps" in " ".join(capsys.readouterr().out.split())


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root writes anywhere")
def test_a_read_only_folder_is_refused_before_any_work(tmp_path, monkeypatch, capsys):
    _no_simulation(monkeypatch)
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        assert main(["run", "pd-0kg", "--duration", "2", "--save", str(ro / "r.npz")]) == 2
        assert f"cannot write in {str(ro)!r}" in _err_line(capsys)
        assert main(["reproduce", "table1", "--out", str(ro / "out")]) == 2
        assert f"cannot write in {str(ro)!r}" in _err_line(capsys)
    finally:
        ro.chmod(0o755)


def test_animate_mp4_without_ffmpeg_is_refused_before_simulating(tmp_path, monkeypatch, capsys):
    import shutil

    _no_simulation(monkeypatch)
    monkeypatch.setattr(shutil, "which", lambda name, *a, **k: None)
    out = tmp_path / "arm.mp4"
    assert main(["animate", "--scenario", "pd-0kg", "--out", str(out)]) == 2
    line = _err_line(capsys)
    assert line.startswith(f"tacitarm: error: --out {str(out)!r}: an .mp4 needs ffmpeg")
    assert "write a .gif" in line
    assert list(tmp_path.iterdir()) == []


def test_the_write_check_leaves_nothing_behind(tmp_path, monkeypatch, capsys):
    from tacitarm.cli._parser import check_out_file, check_out_folder

    assert check_out_folder(str(tmp_path / "a" / "b")) == tmp_path / "a" / "b"
    assert check_out_file(str(tmp_path / "c" / "r.npz"), "--save") == tmp_path / "c" / "r.npz"
    assert list(tmp_path.iterdir()) == []  # no folder made, no probe left


def test_progress_plain_lines_off_a_terminal():
    stream = io.StringIO()
    with Progress(2, stream=stream) as progress:
        progress("first")
        progress("second")
    lines = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue()
    assert lines[0].endswith("[1/2] first") and lines[1].endswith("[2/2] second")


def test_progress_bar_on_a_terminal():
    pytest.importorskip("tqdm")

    class Tty(io.StringIO):
        def isatty(self):
            return True

    stream = Tty()
    with Progress(3, stream=stream) as progress:
        progress("running pd")
        progress("running tacit")
    text = stream.getvalue()
    assert "running tacit" in text and "\r" in text and "/3" in text


def test_readme_first_command(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["reproduce", "table1"]) == 0
    out = capsys.readouterr().out
    assert "Table 1" in out and "CSV written to tacitarm-results/table1.csv" in out
    lines = (tmp_path / "tacitarm-results" / "table1.csv").read_text().splitlines()
    assert len(lines) == 37
    assert [p.name for p in (tmp_path / "tacitarm-results").iterdir()] == ["table1.csv"]


def test_table2_to_csv():
    from tacitarm.experiments.table2 import Table2

    tab = Table2([{"load_kg": 0.0, "energy_j": 12.5, "warm_started": False}], {}, {})
    assert to_csv(tab) == "load_kg,energy_j,warm_started\n0.0,12.5,False\n"


@pytest.mark.slow
def test_table2_csv_prints_csv(tmp_path, capsys):
    """``reproduce table2 --format csv`` once printed text."""
    pytest.importorskip("casadi")
    assert main(["reproduce", "table2", "--format", "csv", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("load_kg,error_rms_m,energy_j") and len(out) == 3
    assert (tmp_path / "table2.csv").read_text().splitlines() == out
    assert len(json.loads((tmp_path / "table2.json").read_text())) == 2


@pytest.mark.slow
def test_reproduce_all_writes_claims_json_and_report(tmp_path, capsys):
    assert main(["reproduce", "all", "--out", str(tmp_path), "--formats", "svg"]) == 0
    out = capsys.readouterr().out
    claims = json.loads((tmp_path / "claims.json").read_text())
    assert all(set(c) == {"id", "claim", "paper", "ours", "verdict", "rule"} for c in claims)
    n_not = sum(c["verdict"] == "not reproduced" for c in claims)
    assert f"{n_not} not reproduced" in out
    report = (tmp_path / "report.html").read_text()
    assert "claims reproduced" in report
    # png is always drawn for the report, beside the formats asked for
    assert (tmp_path / "figures" / "fig3.png").exists()
    assert (tmp_path / "figures" / "fig3.svg").exists()
    try:
        import casadi  # noqa: F401
    except ImportError:
        assert "optimum-energy" not in {c["id"] for c in claims}
    else:
        assert {c["id"]: c["verdict"] for c in claims}["optimum-energy"] == "not reproduced"
        assert (tmp_path / "table2.csv").exists()
    verdicts = {c["id"]: c["verdict"] for c in claims}
    assert verdicts["ff-compensates-interaction"] == "not reproduced"
    assert verdicts["patient-lacks-coordination"] == "reproduced"
    assert (tmp_path / "contrasts.json").exists() and (tmp_path / "cerebellar.json").exists()


# --- a refused atlas leaves no folder (audit 21) -----------------------------------------------
def test_a_refused_atlas_makes_no_results_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["atlas", "--quick", "--threads", "1000"]) == 2
    line = _err_line(capsys)
    assert "--threads must be at most" in line and "(its cores), got 1000" in line
    assert list(tmp_path.iterdir()) == []  # no ./tacitarm-results


def test_an_atlas_refused_by_the_library_removes_the_folder_it_made(tmp_path, monkeypatch, capsys):
    from tacitarm._validation import ParameterError
    from tacitarm.cli import atlas as cli_atlas

    def refused(out, **kwargs):
        out.mkdir(parents=True)
        raise ParameterError("refused after the folder was made")

    monkeypatch.setattr(cli_atlas.atlas_report, "run_atlas", refused)
    assert main(["atlas", "--quick", "--out", str(tmp_path / "new")]) == 2
    assert "refused after the folder was made" in _err_line(capsys)
    assert list(tmp_path.iterdir()) == []
    kept = tmp_path / "kept"
    kept.mkdir()
    assert main(["atlas", "--quick", "--out", str(kept)]) == 2  # one that existed stays
    capsys.readouterr()
    assert kept.is_dir()


# --- SIGTERM turned into a library's failure is still a termination (audit 21) -----------------
def test_a_failure_that_sigterm_caused_is_reported_as_a_termination(monkeypatch, capsys):
    # IPOPT once reported a SIGTERM as 'found no optimal control (NonIpopt_Exception_Thrown)
    # ... try tracking='weighted'', exit 2
    import signal
    import time

    from tacitarm.cli import run as cli_run
    from tacitarm.optimal.periodic import OptimalControlError

    def solver(args):
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(10)
        except KeyboardInterrupt:
            raise OptimalControlError("IPOPT found no optimal control (...)") from None
        raise AssertionError("SIGTERM was not handled")

    monkeypatch.setattr(cli_run, "command", solver)
    assert main(["run", "tacit-0.5kg"]) == 143
    assert _err_line(capsys) == "tacitarm: terminated"
