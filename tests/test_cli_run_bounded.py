"""``tacitarm run`` without --save keeps a bounded record (issue 21)."""

from __future__ import annotations

import pytest

from tacitarm import TacitarmWarning
from tacitarm.cli import main
from tacitarm.cli import run as run_cmd


def table(capsys, *argv) -> str:
    assert main(["run", *argv]) == 0
    return capsys.readouterr().out


def test_a_long_run_prints_the_same_table_from_the_cycle_sums(capsys, monkeypatch):
    full = table(capsys, "tacit-0.5kg", "--duration", "20")
    monkeypatch.setattr(run_cmd, "KEEP_STEPS", 3000)
    recorded = []
    real = run_cmd.simulate

    def spy(spec, **kw):
        recorded.append(kw.get("record"))
        return real(spec, **kw)

    monkeypatch.setattr(run_cmd, "simulate", spy)
    bounded = table(capsys, "tacit-0.5kg", "--duration", "20")
    assert recorded == ["every:7"]  # 20,000 steps kept as 2,858 rows
    assert bounded == full


def test_a_long_run_still_reports_its_health(monkeypatch, capsys):
    monkeypatch.setattr(run_cmd, "KEEP_STEPS", 5000)
    with pytest.warns(TacitarmWarning, match="turned .* full turns"):
        main(["run", "tacit-0.5kg", "--load", "1.0"])
    capsys.readouterr()


# --- SIGTERM stops a long compiled run (audit 21, 8h) ------------------------------------------
def test_sigterm_stops_a_long_run_at_once(tmp_path):
    # the loop is compiled and runs for minutes: the handler once waited for it to return
    import os
    import signal
    import subprocess
    import sys
    import time

    env = dict(os.environ, PYTHONUNBUFFERED="1")
    code = "import sys; from tacitarm.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.Popen(
        [sys.executable, "-c", code, "run", "tacit-0kg", "--duration", "5e5"],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stderr is not None
        first = proc.stderr.readline()  # the progress line, just before the simulation
        assert "simulating tacit-0kg" in first, first
        time.sleep(3.0)  # inside the compiled loop by now
        assert proc.poll() is None, "the run ended before it was terminated"
        sent = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
        waited = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 143, err
    assert waited < 10.0, f"took {waited:.1f} s to stop"
    assert err.strip().splitlines() == ["tacitarm: terminated"]
    assert out == ""
    assert list(tmp_path.iterdir()) == []  # nothing written, no temporary file
