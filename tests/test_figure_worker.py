"""The paper's figures drawn by a child process, its answer checked before it counts.

See :mod:`tacitarm.reporting._figure_worker`.
"""

import hashlib
import logging
import sys

import pytest

pytest.importorskip("matplotlib")

from tacitarm.experiments import paper_runs
from tacitarm.reporting import figures
from tacitarm.reporting._figure_worker import FigureProcess

CHEAP = ["fig7", "fig8"]  # the two quickest to draw


@pytest.fixture(scope="module")
def runs():
    return paper_runs.run_paper()


def digests(folder):
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in folder.iterdir()}


@pytest.mark.slow
def test_the_child_and_this_process_share_the_figures(runs, tmp_path):
    lines = []
    child = FigureProcess(lines.append)
    child.draw(runs, tmp_path / "a", ("png", "svg"), CHEAP)
    mine = child.take()  # the child may have asked for the first one already
    drawn = child.result()
    here = (
        {}
        if mine is None
        else figures.make_figures(runs, tmp_path / "a", formats=("png", "svg"), only=(mine,))
    )
    assert child.take() is None
    assert sorted([*drawn, *here]) == CHEAP and not set(drawn) & set(here)
    for name, paths in drawn.items():
        assert paths == [tmp_path / "a" / f"{name}.png", tmp_path / "a" / f"{name}.svg"]
    assert lines == [f"drawing {name}" for name in drawn]
    # the same files as this process draws (PNG; SVG carries a date)
    alone = figures.make_figures(runs, tmp_path / "b", formats=("png",), only=CHEAP)
    ours = {k: v for k, v in digests(tmp_path / "a").items() if k.endswith(".png")}
    assert ours == digests(tmp_path / "b") and len(alone) == 2


@pytest.mark.slow
def test_a_file_changed_after_the_child_drew_it_is_not_taken(runs, tmp_path, caplog):
    child = FigureProcess()
    child.draw(runs, tmp_path, ("png",), ["fig8"])
    child._proc.wait()
    with open(tmp_path / "fig8.png", "ab") as fh:
        fh.write(b"\0")
    with caplog.at_level(logging.WARNING, logger="tacitarm"):
        assert child.result() == {}  # for the caller to draw again
    assert "exit status 0; fig8 drawn here instead" in caplog.text


@pytest.mark.slow
def test_a_failure_in_the_child_is_a_warning_with_its_message(tmp_path, caplog):
    child = FigureProcess()
    child.draw("not runs", tmp_path, ("png",), ["fig8"])
    with caplog.at_level(logging.WARNING, logger="tacitarm"):
        assert child.result() == {}
    assert "exit status 1 (AttributeError" in caplog.text and "fig8 drawn here" in caplog.text


@pytest.mark.slow
def test_a_stopped_child_leaves_no_file(runs, tmp_path, caplog):
    child = FigureProcess()
    child.draw(runs, tmp_path, ("png",), list(figures.FIGURES))
    child.stop()
    assert child.take() is None
    assert all(not p.name.startswith(".") for p in tmp_path.iterdir())  # no temporary file
    assert len(list(tmp_path.iterdir())) < len(figures.FIGURES)
    with caplog.at_level(logging.WARNING, logger="tacitarm"):
        child.result()
    assert "the figure process ended with exit status" in caplog.text


@pytest.mark.slow
def test_the_child_does_not_import_from_the_working_folder(runs, tmp_path, monkeypatch):
    shadow = tmp_path / "tacitarm"
    shadow.mkdir()
    (shadow / "__init__.py").write_text("raise SystemExit('the shadow package was imported')\n")
    monkeypatch.chdir(tmp_path)
    child = FigureProcess()
    child.draw(runs, tmp_path / "out", ("png",), ["fig8"])
    assert list(child.result()) == ["fig8"]


@pytest.mark.slow  # the pipeline, its figures drawn in this process
def test_reproduce_all_draws_what_the_child_did_not(tmp_path, monkeypatch, caplog):
    """A child that cannot start Python leaves every figure to the pipeline, with a warning."""
    from tacitarm.experiments import contrasts
    from tacitarm.reporting import reproduce

    real = contrasts.contrasts
    monkeypatch.setattr(
        contrasts,
        "contrasts",
        lambda **kw: real(duration=4.0, controllers=("tacit", "fel_ik"), **kw),
    )
    monkeypatch.setattr(sys, "executable", "/bin/false")
    with caplog.at_level(logging.WARNING, logger="tacitarm"):
        done = reproduce.reproduce_all(tmp_path, table2=False)
    assert sorted(done.figures) == sorted(figures.FIGURES)
    assert all(p.is_file() for ps in done.figures.values() for p in ps)
    assert "the figure process ended with exit status 1" in caplog.text
