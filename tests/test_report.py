"""The report, its claims, and the animation (matplotlib, drawn headless)."""

import html

import pytest

pytest.importorskip("matplotlib")

from tacitarm.cli import main
from tacitarm.experiments.claims import check_claims
from tacitarm.experiments.figures import FIGURES, make_figures, run_paper
from tacitarm.experiments.presets import scenario
from tacitarm.experiments.report import write_report


@pytest.fixture(scope="module")
def short():
    return scenario("tacit-0.5kg").run(duration=4.0)


@pytest.fixture(scope="module")
def runs():
    return run_paper()


def test_report_names_every_claim_and_its_number(runs, tmp_path):
    paths = make_figures(runs, tmp_path, formats=("png",))
    claims = check_claims(runs.metrics, [m for _, m in runs.directions])
    assert len(claims) == 9
    report = write_report(tmp_path / "report.html", table1_text="T1", table2_text=None,
                          figures=paths, claims=claims, settings={})  # fmt: skip
    text = report.read_text()
    for c in claims:
        assert html.escape(c.text) in text and html.escape(c.ours) in text
    assert text.count("data:image/png;base64,") == len(FIGURES)
    # the verdicts are computed: the FB share at 0 kg is about 11 %, within 4 points of 12 %
    assert claims[0].reproduced


def test_animation_gif(short, tmp_path):
    path = short.save(tmp_path / "run.npz")
    out = tmp_path / "arm.gif"
    assert main(["animate", "--result", str(path), "--out", str(out), "--stop", "1",
                 "--fps", "5"]) == 0  # fmt: skip
    assert out.stat().st_size > 1000 and out.read_bytes()[:3] == b"GIF"


def test_animation_rejects_bad_window(short, tmp_path, capsys):
    path = short.save(tmp_path / "run.npz")
    assert main(["animate", "--result", str(path), "--out", str(tmp_path / "a.gif"),
                 "--start", "3", "--stop", "2"]) == 2  # fmt: skip
    assert "start and stop [s]" in capsys.readouterr().err


def test_mp4_without_ffmpeg_is_a_clear_error(short, tmp_path):
    import shutil

    from tacitarm import ParameterError
    from tacitarm.plots.animation import animate_arm

    if shutil.which("ffmpeg") is not None:
        out = animate_arm(short, tmp_path / "arm.mp4", stop=1.0, fps=5)
        assert out.stat().st_size > 1000
    else:
        with pytest.raises(ParameterError, match="needs ffmpeg"):
            animate_arm(short, tmp_path / "arm.mp4", stop=1.0)
