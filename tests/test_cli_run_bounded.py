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
