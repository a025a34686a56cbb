"""The command line of experiment files: run FILE.toml, sweep (run, --dry-run, --status), atlas."""

from __future__ import annotations

import math
import sys
import types
from pathlib import Path

import pytest

from tacitarm.cli import atlas as cli_atlas
from tacitarm.cli import main
from tacitarm.result import SimulationResult

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

ONE_RUN = """
name = "short"
[run]
controller = "tacit"
load_kg = 0.5
duration_s = 6.0
[run.gains]
k = 25.0
"""

SMALL_SWEEP = """
name = "tiny"
[run]
duration_s = 4.0
[sweep]
controller = ["pd", "tacit"]
load_kg = [0.0, 0.5]
"""


def _err_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("tacitarm:")]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def _file(tmp_path: Path, text: str, name: str = "exp.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _has_store() -> bool:
    try:
        from tacitarm.sweeps import runner, store
    except ImportError:
        return False
    return hasattr(runner, "run_sweep") and hasattr(store, "status")


needs_store = pytest.mark.xfail(
    not _has_store(),
    reason="the store engineer's tacitarm.sweeps.runner/store are not there yet",
    strict=False,
)


# --- run FILE.toml -----------------------------------------------------------------------------
@pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")
def test_run_file_prints_every_cycle_and_saves(tmp_path, capsys):
    path = _file(tmp_path, ONE_RUN)
    save = tmp_path / "out" / "r.npz"
    save.parent.mkdir()  # --save makes no folder
    assert main(["run", str(path), "--save", str(save)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("short: tacit (k 25 N/m, C 0.15 1/s); paper arm, load 0.5 kg")
    rows = [r for r in (ln.split() for ln in out.splitlines()) if len(r) == 7 and r[0].isdigit()]
    assert [r[0] for r in rows] == ["2", "4", "6"]
    assert "3 cycles" in out and "FB share" in out
    res = SimulationResult.load(save)
    assert math.isclose(res.arm.load_mass, 0.3 * 0.5)
    assert res.controller["gains"]["k"] == 25.0
    assert math.isclose(len(res.t) * res.dt, 6.0)


@pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")
def test_run_file_csv(tmp_path, capsys):
    path = _file(tmp_path, ONE_RUN.replace('"tacit"', '"high_gain_pd"'))
    assert main(["run", str(path), "--format", "csv"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "t_end_s,error_rms_m,energy_j,energy_ff_j,energy_fb_j,share_ff,share_fb"
    assert len(lines) == 4 and all(float(ln.split(",")[3]) == 0.0 for ln in lines[1:])


def test_run_file_with_a_sweep_points_to_sweep(tmp_path, capsys):
    path = _file(tmp_path, SMALL_SWEEP)
    assert main(["run", str(path)]) == 2
    line = _err_line(capsys)
    assert "holds a sweep of 4 runs (over controller, load_kg)" in line
    assert f"'tacitarm sweep {path} --out DIR'" in line


@pytest.mark.parametrize(
    ("argv", "key"),
    [(["--load", "0.2"], "run.load_kg"), (["--k", "30"], "run.gains.k"),
     (["--duration", "4"], "run.duration_s"), (["--dt", "0.0005"], "run.dt_s"),
     (["--engine", "mujoco"], "run.engine")],
)  # fmt: skip
def test_run_file_refuses_scenario_options(argv, key, tmp_path, capsys):
    path = _file(tmp_path, ONE_RUN)
    assert main(["run", str(path), *argv]) == 2
    line = _err_line(capsys)
    assert line.startswith(f"tacitarm: error: {argv[0]} changes a named scenario")
    assert f"set {key} in" in line


def test_run_file_errors_are_one_line(tmp_path, capsys):
    assert main(["run", str(tmp_path / "missing.toml")]) == 2
    assert "experiment file" in _err_line(capsys)
    bad = _file(tmp_path, "[run.gains]\nC = -1.0\n")
    assert main(["run", str(bad)]) == 2
    assert _err_line(capsys) == "tacitarm: error: run.gains.C: must be >= 0 [1/s], got -1.0"
    bad = _file(tmp_path, "[run\n", "broken.toml")
    assert main(["run", str(bad)]) == 2
    assert "is not valid TOML" in _err_line(capsys)


# --- sweep --dry-run -----------------------------------------------------------------------------
def test_dry_run_says_runs_columns_and_time(capsys):
    assert main(["sweep", str(EXAMPLES / "gain_atlas.toml"), "--dry-run", "--threads", "2"]) == 0
    out = capsys.readouterr().out
    assert "experiment 'gain_atlas'" in out and "2028 runs" in out
    assert "load_kg (3 values: 0, 0.5, 1)" in out
    assert "gains.k (26 values: 5 ... 80)" in out and "gains.C (26 values: 0.02 ... 0.6)" in out
    assert "runs of 70 s; 1.42e+08 arm steps in all" in out
    assert "estimated time:" in out and "on 2 threads" in out


def test_dry_run_of_samples_and_of_a_single_run(tmp_path, capsys):
    assert main(["sweep", str(EXAMPLES / "lhs_gains.toml"), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "200 runs" in out and "gains.k (lhs sample of 100 in [5, 80], log)" in out
    assert main(["sweep", str(_file(tmp_path, ONE_RUN)), "--dry-run"]) == 0
    assert "swept: nothing" in capsys.readouterr().out


def test_dry_run_runs_nothing(tmp_path, capsys, monkeypatch):
    import tacitarm.simulation.batch as batch

    def boom(*a, **k):
        raise AssertionError("a simulation started")

    monkeypatch.setattr(batch, "simulate_batch", boom)
    assert main(["sweep", str(_file(tmp_path, SMALL_SWEEP)), "--dry-run", "--out",
                 str(tmp_path / "none")]) == 0  # fmt: skip
    assert "4 runs" in capsys.readouterr().out
    assert not (tmp_path / "none").exists()


# --- sweep FILE --out DIR and --status --------------------------------------------------------
@needs_store
@pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")
def test_sweep_runs_resumes_and_reports_status(tmp_path, capsys):
    path = _file(tmp_path, SMALL_SWEEP)
    out = tmp_path / "store"
    assert main(["sweep", str(path), "--out", str(out), "--threads", "1"]) == 0
    text = capsys.readouterr().out
    assert "4 of 4 runs stored" in text and "runs.parquet" in text
    from tacitarm.sweeps import store

    assert store.status(out)["complete"]
    runs = store.load(out).runs
    assert len(runs) == 4 and {"controller", "load_kg"} <= set(runs.columns)
    # the same command again: nothing to run
    assert main(["sweep", str(path), "--out", str(out)]) == 0
    assert "4 of 4 runs stored" in capsys.readouterr().out
    assert main(["sweep", "--status", str(out)]) == 0
    status = capsys.readouterr().out
    assert "sweep 'tiny'" in status and "4 of 4" in status and "complete" in status
    # a dry run beside the store says it would resume
    assert main(["sweep", str(path), "--dry-run", "--out", str(out)]) == 0
    assert "holds 4 of 4 runs of this sweep" in capsys.readouterr().out
    # a changed file is refused, saying what changed
    changed = _file(tmp_path, SMALL_SWEEP.replace("duration_s = 4.0", "duration_s = 6.0"))
    assert main(["sweep", str(changed), "--out", str(out)]) == 2
    assert "duration_s" in _err_line(capsys)


@needs_store
def test_interrupted_sweep_says_how_to_resume(tmp_path, capsys, monkeypatch):
    from tacitarm.sweeps import runner

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "run_sweep", interrupted)
    out = tmp_path / "store"
    assert main(["sweep", str(_file(tmp_path, SMALL_SWEEP)), "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert err.startswith(
        "tacitarm: interrupted; the stored runs are kept; rerun the same command"
    )


@needs_store
def test_sweep_passes_its_options_to_run_sweep(tmp_path, capsys, monkeypatch):
    from tacitarm.sweeps import runner

    seen = {}

    def fake(experiment, out_dir, **kwargs):
        seen.update(kwargs, name=experiment.name, out=out_dir)
        return "done"

    monkeypatch.setattr(runner, "run_sweep", fake)
    path = _file(tmp_path, SMALL_SWEEP)
    argv = ["sweep", str(path), "--out", str(tmp_path / "s"), "--scheduler",
            "tcp://127.0.0.1:8786", "--threads", "3", "--chunk-size", "7"]  # fmt: skip
    assert main(argv) == 0
    assert seen == {"workers": None, "scheduler": "tcp://127.0.0.1:8786", "threads": 3,
                    "chunk_size": 7, "name": "tiny", "out": tmp_path / "s",
                    "security": None}  # fmt: skip
    assert main(["sweep", str(path), "--out", str(tmp_path / "s"), "--workers", "2"]) == 0
    assert seen["workers"] == 2 and seen["scheduler"] is None


@needs_store
@pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")
def test_status_of_a_damaged_store_prints_its_problems_and_exits_2(tmp_path, capsys):
    exp = _file(tmp_path, "[run]\nduration_s = 2.0\n[sweep]\nload_kg = [0.0, 0.5]\n")
    out = tmp_path / "store"
    assert main(["sweep", str(exp), "--out", str(out), "--threads", "1"]) == 0
    capsys.readouterr()
    assert main(["sweep", "--status", str(out)]) == 0  # a sound store: 0
    assert "complete" in capsys.readouterr().out
    runs = out / "runs.parquet"
    runs.write_bytes(runs.read_bytes()[:100])  # truncated
    assert main(["sweep", "--status", str(out)]) == 2
    captured = capsys.readouterr()
    assert "damaged: 1 file missing, damaged or not this sweep's" in captured.out
    assert "  problem " in captured.out and "runs.parquet" in captured.out
    err = [ln for ln in captured.err.splitlines() if ln.startswith("tacitarm:")]
    assert err == [
        f"tacitarm: error: --status {str(out)!r}: the store has 1 problem (listed above); "
        f"rerun the sweep with --out {out} to compute the damaged or missing runs again"
    ]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        ([], "sweep needs an experiment FILE.toml (or --status DIR)"),
        (["{file}"], "sweep needs --out DIR"),
        (["{file}", "--out", "{tmp}/o", "--workers", "0"], "--workers must be >= 1, got 0"),
        (["{file}", "--out", "{tmp}/o", "--threads", "0"], "--threads must be >= 1, got 0"),
        (["{file}", "--out", "{tmp}/o", "--workers", "2", "--scheduler", "tcp://h:1"],
         "not both"),
        (["{file}", "--out", "{tmp}/o", "--scheduler", "localhost"],
         "--scheduler 'localhost' is not a Dask scheduler address"),
        (["{file}", "--out", "{tmp}/o", "--scheduler", "http://h:1"],
         "--scheduler 'http://h:1' has the scheme 'http://'"),
        (["{file}", "--out", "{tmp}/o", "--scheduler", "tls://127.0.0.1:1"],
         "--scheduler 'tls://127.0.0.1:1' needs TLS credentials"),
        (["{file}", "--out", "{tmp}/o", "--tls-ca-file", "{tmp}/ca.pem"],
         "secure a Dask cluster: give them with --scheduler"),
        (["{file}", "--out", "{tmp}/o", "--scheduler", "tls://127.0.0.1:1", "--tls-cert",
          "{tmp}/c.pem"], "mutual TLS needs --tls-ca-file"),
        (["{file}", "--out", "{tmp}/exp.toml"], "is an existing file; --out must be a folder"),
        (["{tmp}/missing.toml", "--dry-run"], "does not exist"),
        (["--status", "{tmp}/nowhere"], "--status '{tmp}/nowhere': no such folder"),
        (["{file}", "--status", "{tmp}"], "--status DIR reads a sweep folder and takes nothing"),
    ],
)  # fmt: skip
def test_sweep_mistakes_are_one_line(argv, message, tmp_path, capsys):
    path = _file(tmp_path, SMALL_SWEEP)
    argv = [a.format(file=path, tmp=tmp_path) for a in argv]
    assert main(["sweep", *argv]) == 2
    assert message.format(tmp=tmp_path) in _err_line(capsys)


def test_sweep_file_mistake_names_the_key(tmp_path, capsys):
    path = _file(tmp_path, '[sweep]\n"gains.k" = [10.0, 20.0, -5.0]\n')
    assert main(["sweep", str(path), "--dry-run"]) == 2
    assert _err_line(capsys).startswith('tacitarm: error: sweep."gains.k"[2]: run.gains.k:')


def test_sweep_help(capsys):
    assert main(["sweep", "--help"]) == 0
    out = capsys.readouterr().out
    for option in ("--out", "--dry-run", "--status", "--workers", "--scheduler", "--threads"):
        assert option in out


# --- atlas -------------------------------------------------------------------------------------
def test_atlas_is_wired_to_run_atlas(tmp_path, capsys, monkeypatch):
    seen = {}

    def run_atlas(out_dir, *, quick=False, threads=None, progress=None):
        seen.update(out=Path(out_dir), quick=quick, threads=threads, progress=progress)
        return types.SimpleNamespace(
            report=Path(out_dir) / "atlas.html", findings=["tacit learning stops at 1 kg."]
        )

    fake = types.ModuleType("tacitarm.reporting.atlas")
    fake.run_atlas = run_atlas
    monkeypatch.setattr(cli_atlas, "atlas_report", fake)
    assert main(["atlas", "--out", str(tmp_path / "a"), "--quick", "--threads", "1"]) == 0
    assert seen == {"out": tmp_path / "a", "quick": True, "threads": 1, "progress": None}
    out = capsys.readouterr().out
    assert "tacit learning stops at 1 kg." in out
    assert f"report written to {tmp_path / 'a' / 'atlas.html'}" in out
    assert main(["atlas", "--out", str(tmp_path / "a"), "--threads", "0"]) == 2
    assert "--threads must be >= 1, got 0" in _err_line(capsys)


def test_atlas_missing_or_bad_out(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(cli_atlas, "atlas_report", None)  # as without pyarrow or matplotlib
    monkeypatch.setattr(cli_atlas, "ATLAS_MISSING", "No module named 'pyarrow' (test)")
    assert main(["atlas", "--out", str(tmp_path)]) == 2
    assert "the atlas is not available" in _err_line(capsys)
    f = _file(tmp_path, "x", "file")
    assert main(["atlas", "--out", str(f)]) == 2
    assert "is an existing file; --out must be a folder" in _err_line(capsys)


def test_a_closed_output_pipe_does_not_stop_the_sweep(tmp_path):
    # `tacitarm sweep ... | head -1`: once the reader is gone every write fails; the
    # progress lines stop, the store is finished and consolidated, and the command
    # ends quietly with 141 (128 + SIGPIPE) instead of an error
    import os
    import subprocess

    exp = tmp_path / "tiny.toml"
    exp.write_text("[run]\nduration_s = 2.0\n[sweep]\nload_kg = [0.0, 0.5]\n")
    r, w = os.pipe()
    os.close(r)
    tacitarm = Path(sys.executable).with_name("tacitarm")
    proc = subprocess.Popen(
        [str(tacitarm), "sweep", str(exp), "--out", str(tmp_path / "s")], stdout=w, stderr=w
    )
    os.close(w)
    assert proc.wait(timeout=300) == 141
    from tacitarm.sweeps import status

    info = status(tmp_path / "s")
    assert info["complete"] and info["runs_done"] == 2
