"""One writer of figure files (tacitarm.plots._files): every saved figure goes through it."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import tacitarm
from tacitarm import ParameterError
from tacitarm.plots._files import FIGURE_FORMATS, figure_folder, figure_formats, save_figure

ROOT = Path(tacitarm.__file__).parent


def test_only_the_one_writer_calls_savefig():
    allowed = {ROOT / "plots" / "_files.py"}
    callers = []
    for f in sorted(ROOT.rglob("*.py")):
        if "_generated" in f.parts or f in allowed:
            continue
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Attribute) and node.attr == "savefig":
                callers.append(f"{f.relative_to(ROOT)}:{node.lineno}")
    assert not callers, callers


def test_formats_and_folder_are_checked_by_name(tmp_path):
    assert figure_formats("png") == ("png",)
    assert figure_formats(["svg", "pdf"]) == ("svg", "pdf")
    with pytest.raises(ParameterError, match=r"format.*'gif'"):
        figure_formats(("png", "gif"))
    with pytest.raises(ParameterError, match=r"formats must name at least one of .*got \(\)"):
        figure_formats(())
    (tmp_path / "a-file").write_text("")
    with pytest.raises(ParameterError, match="out_dir must be a folder, got the file"):
        figure_folder(tmp_path / "a-file")
    assert figure_folder(tmp_path / "new" / "deep").is_dir()
    assert set(FIGURE_FORMATS) == {"png", "pdf", "svg"}


def test_save_figure_writes_each_format_and_no_temporary_file(tmp_path):
    pytest.importorskip("matplotlib")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2, 2))
    fig.subplots().plot([0, 1], [1, 0])
    paths = save_figure(fig, tmp_path, "line", ("png", "svg"), dpi=50)
    assert [p.name for p in paths] == ["line.png", "line.svg"]
    assert paths[0].read_bytes().startswith(b"\x89PNG") and b"<svg" in paths[1].read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["line.png", "line.svg"]
    with pytest.raises(ParameterError, match="dpi"):
        save_figure(fig, tmp_path, "line", ("png",), dpi=0)


def test_the_force_field_figures_check_their_formats(tmp_path):
    from tacitarm.plots.forcefield import make_forcefield_figures

    with pytest.raises(ParameterError, match=r"format.*'gif'"):
        make_forcefield_figures(object(), tmp_path, formats=("gif",))  # before any drawing
