"""The issue-11 commands on short versions: contrasts, cerebellar, sensorimotor, forcefield."""

import json

import pytest

from tacitarm.cli import main

pytestmark = pytest.mark.filterwarnings("ignore::tacitarm.TacitarmWarning")


def test_reproduce_contrasts_short(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    assert (
        main(
            [
                "reproduce",
                "contrasts",
                "--duration",
                "4",
                "--intervals",
                "10",  # FEL (b)'s optimum on the coarsest grid: the wiring, not the paper
                "--out",
                str(tmp_path),
                "--format",
                "json",
            ]
        )
        == 0
    )
    rows = json.loads(capsys.readouterr().out)
    data = rows if isinstance(rows, list) else rows.get("rows", rows)
    assert {r["controller"] for r in data} == {"pd", "tacit", "fel_ik", "fel_optimal"}
    assert (tmp_path / "contrasts.json").exists() and (tmp_path / "contrasts.png").exists()


def test_reproduce_contrasts_refuses_intervals_out_of_range(tmp_path, capsys):
    assert main(["reproduce", "contrasts", "--intervals", "5", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--intervals 5: must be from 10 to 500" in err
    assert not list(tmp_path.iterdir())  # refused before any run


def test_reproduce_cerebellar_short(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    assert (
        main(
            [
                "reproduce",
                "cerebellar",
                "--levels",
                "1,0",
                "--duration",
                "4",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    assert "JSON written" in capsys.readouterr().out
    assert (tmp_path / "cerebellar.json").exists()


@pytest.mark.slow
def test_reproduce_sensorimotor_short(tmp_path, capsys):
    assert (
        main(
            [
                "reproduce",
                "sensorimotor",
                "--duration",
                "4",
                "--seeds",
                "1",
                "--out",
                str(tmp_path),
                "--format",
                "json",
            ]
        )
        == 0
    )
    data = json.loads(capsys.readouterr().out)
    assert len(data["rows"]) == 11 + 5


def test_reproduce_forcefield_short(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    assert (
        main(
            [
                "reproduce",
                "forcefield",
                "--controllers",
                "pd,tacit",
                "--baseline",
                "8",
                "--learning",
                "8",
                "--washout",
                "8",
                "--catch-every",
                "4",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    assert (tmp_path / "forcefield.json").exists()
    assert list(tmp_path.glob("forcefield_*.png"))


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["reproduce", "cerebellar", "--levels", "1,2"], "--levels must be"),
        (["reproduce", "cerebellar", "--duration", "3"], "whole number of 2 s cycles"),
        (["reproduce", "sensorimotor", "--seeds", "0"], "--seeds must be >= 1"),
        (["reproduce", "contrasts", "--load", "1"], "unrecognized"),
    ],
)
def test_bad_options_are_named(argv, message, tmp_path, capsys):
    assert main([*argv, "--out", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err
