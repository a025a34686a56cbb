"""The report, its figure notes, and the animation (matplotlib, drawn headless)."""

import html
import re

import pytest

pytest.importorskip("matplotlib")

from tacitarm.cli import main
from tacitarm.experiments.claims import check_claims, unchecked_claims
from tacitarm.experiments.paper_runs import run_paper
from tacitarm.experiments.table1 import tabulate
from tacitarm.paper import scenario
from tacitarm.reporting import claims_summary as summary
from tacitarm.reporting.figures import FIGURES, make_figures
from tacitarm.reporting.paper import figure_notes, git_commit, provenance, write_report


@pytest.fixture(scope="module")
def short():
    return scenario("tacit-0.5kg").run(duration=4.0)


@pytest.fixture(scope="module")
def runs():
    return run_paper()


@pytest.fixture(scope="module")
def page(runs, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report")
    paths = make_figures(runs, tmp, formats=("png",))
    claims = check_claims(runs)
    settings = {"engine": "native", "dt": 0.001}
    report = write_report(
        tmp / "report.html",
        table1=tabulate(runs.metrics, {**settings, "integrator": "semi_implicit_euler",
                                       "com": "de_leva", "energy": "abs_work"}),
        table2=None,
        figures=paths,
        claims=claims,
        settings=settings,
        notes=figure_notes(runs, claims),
        unchecked=unchecked_claims(None),
    )  # fmt: skip
    return report.read_text(), claims, tmp


def test_report_names_every_claim_and_its_verdict(page):
    text, claims, _ = page
    for c in claims:
        assert html.escape(c.text) in text and html.escape(c.ours) in text
        assert f"id='{c.id}'" in text
    assert text.count("data:image/png;base64,") == len(FIGURES)


def test_summary_at_the_top_names_the_failures(page):
    text, claims, _ = page
    body = text[text.index("<body>") :]
    first = body[: body.index("<h2>")]
    assert html.escape(summary(claims, name_failing=False)) in first
    assert "13 of 21 claims reproduced, 4 marginal, 4 not reproduced" in first
    for c in claims:
        if c.verdict == "not reproduced":
            assert html.escape(c.text) in first
    # the claim that needs Table 2 is listed as not checked, with the reason
    assert "Not checked:" in first and "casadi" in first


def test_settings_version_commit_and_date(page):
    text, _, _ = page
    from tacitarm import __version__

    assert "<h2>Settings</h2><table>" in text
    assert "<td>engine</td><td>native</td>" in text
    assert f"<td>tacitarm version</td><td>{__version__}</td>" in text
    assert "<td>git commit</td>" in text
    assert re.search(r"<td>date</td><td>\d{4}-\d\d-\d\d \d\d:\d\d UTC</td>", text)


def test_tables_fit_the_column(page):
    text, _, _ = page
    style = text[text.index("<style>") : text.index("</style>")]
    assert "table-layout:fixed" in style and "width:100%" in style
    assert "overflow-wrap:anywhere" in style
    # Table 1 is an HTML table, not a wide preformatted block
    assert "<pre>" not in text and "<th>tacit FF [J]</th>" in text


def test_each_figure_has_a_note_of_what_matches(page, runs):
    text, claims, _ = page
    notes = figure_notes(runs, claims)
    assert set(notes) == set(FIGURES)
    for name, note in notes.items():
        assert note.startswith("Matches:") and "Differs:" in note, name
        assert html.escape(note) in text
    # computed from the runs: direction 2's growing error and the energy gap of Fig. 7
    assert "direction 2 converges (not reproduced" in notes["fig9"]
    assert "0.261 m" in notes["fig9"]
    assert "energy at 70 s 25.7 J (paper 23.2 J" in notes["fig7"].split("Differs:")[1]


@pytest.fixture(scope="module")
def discussion_page(runs, tmp_path_factory):
    """The report with the contrast with FEL (no FEL (b)) and the cerebellar scale."""
    from tacitarm.experiments.cerebellar import cerebellar
    from tacitarm.experiments.contrasts import contrasts

    tmp = tmp_path_factory.mktemp("discussion")
    con = contrasts(loads=(0.0, 0.5), duration=70.0, controllers=("pd", "tacit", "fel_ik"))
    scale = cerebellar(levels=(1.0, 0.5, 0.2, 0.0), duration=70.0, load=0.5)
    claims = check_claims(runs, contrasts=con, cerebellar=scale)
    settings = {"engine": "native", "dt": 0.001}
    report = write_report(
        tmp / "report.html",
        table1=tabulate(runs.metrics, {**settings, "integrator": "semi_implicit_euler",
                                       "com": "de_leva", "energy": "abs_work"}),
        table2=None,
        figures={},
        claims=claims,
        settings=settings,
        unchecked=unchecked_claims(None, contrasts=con, cerebellar=scale),
        contrasts=con,
        cerebellar=scale,
        info={"tacitarm version": "test"},
    )  # fmt: skip
    return report.read_text(), claims, tmp


def test_without_the_experiments_their_sections_are_left_out(page):
    text, _, _ = page
    assert "id='contrasts'" not in text and "id='cerebellar'" not in text
    # ... and their claims are listed as not checked
    first = text[: text.index("<h2>")]
    assert "tacit learning finds a way to compensate the interaction torques" in first
    assert "needs the contrast with FEL" in first and "needs the cerebellar patient scale" in first


def test_discussion_claims_in_the_summary_and_the_table(discussion_page):
    text, claims, _ = discussion_page
    first = text[: text.index("<h2>")]
    assert "15 of 27 claims reproduced, 4 marginal, 8 not reproduced" in first
    for cid in ("ff-compensates-interaction", "patient-curved-path",
                "fel-no-energy-optimisation", "adaptability-similar-to-fel"):  # fmt: skip
        c = next(c for c in claims if c.id == cid)
        assert c.verdict == "not reproduced"
        assert f"<a href='#{cid}'>{html.escape(c.text)}</a>" in first
        assert f"<tr id='{cid}'>" in text and html.escape(c.ours) in text
    assert "<tr id='patient-lacks-coordination'>" in text
    # only Table 2 and FEL (b) are not checked
    checked = first[first.index("Not checked:") :]
    assert "model-based optimum" in checked and "FEL (b)" in checked
    assert "interaction torques" not in checked


def test_contrast_and_cerebellar_tables(discussion_page):
    text, _, tmp = discussion_page
    con = text[text.index("<h2 id='contrasts'>") : text.index("<h2 id='cerebellar'>")]
    for head in ("controller", "load [kg]", "final error [m]", "final energy [J]",
                 "FB share", "cycles to learn"):  # fmt: skip
        assert f"<th>{head}</th>" in con
    assert "<td>FEL (a): IK, null-space pull</td><td class='num'>0.5</td>" in con
    assert "22.32" in con and "25.73" in con and "13.60" in con
    assert "<a href='#fel-no-energy-optimisation'>" in con
    cb = text[text.index("<h2 id='cerebellar'>") : text.index("<h2>Figures</h2>")]
    assert cb.count("<tr>") == 1 + 4  # the head and one row per level
    assert "<td class='num'>+0.82</td>" in cb and "<td class='num'>-0.19</td>" in cb
    assert "<td class='num'>17.4 %</td>" in cb and "<td class='num'>11.1 %</td>" in cb
    assert "<td class='num'>1.01 / 1.01</td>" in cb  # the FF mean is the gravity torque
    assert "<a href='#patient-lacks-coordination'>" in cb
    # compact tables in the page's fixed layout, no preformatted blocks; written atomically
    assert "<pre>" not in text and "table-layout:fixed" in text
    assert not [p for p in tmp.iterdir() if ".tmp-" in p.name]


def test_report_is_written_atomically(page):
    _, _, tmp = page
    assert not [p for p in tmp.iterdir() if ".tmp-" in p.name]


def test_git_commit_tolerates_a_folder_outside_git(tmp_path):
    assert git_commit(tmp_path) is None
    assert git_commit(tmp_path / "missing") is None
    info = provenance()
    assert set(info) == {"tacitarm version", "git commit", "date"}


def test_animation_gif(short, tmp_path, capsys):
    path = short.save(tmp_path / "run.npz")
    out = tmp_path / "arm.gif"
    assert main(["animate", "--result", str(path), "--out", str(out), "--stop", "1",
                 "--fps", "5"]) == 0  # fmt: skip
    assert out.stat().st_size > 1000 and out.read_bytes()[:3] == b"GIF"
    err = capsys.readouterr().err
    assert "frame 5/5" in err and "\r" not in err  # progress as plain lines off a terminal
    assert not [p for p in tmp_path.iterdir() if ".tmp-" in p.name]


def test_animation_rejects_bad_window(short, tmp_path, capsys):
    path = short.save(tmp_path / "run.npz")
    assert main(["animate", "--result", str(path), "--out", str(tmp_path / "a.gif"),
                 "--start", "3", "--stop", "2"]) == 2  # fmt: skip
    assert "start and stop [s]" in capsys.readouterr().err


def test_animation_caps_the_frames(short, tmp_path, capsys):
    """``--speed 1e-9`` once grew to 24 GB; now it is refused before any frame is drawn."""
    from tacitarm import ParameterError
    from tacitarm.plots.animation import MAX_FRAMES, animate_arm

    path = short.save(tmp_path / "run.npz")
    out = tmp_path / "a.gif"
    assert main(["animate", "--result", str(path), "--out", str(out), "--speed", "1e-9"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tacitarm: error: the animation would have")
    for word in ("--speed", "--fps", "--start", "--stop", str(MAX_FRAMES)):
        assert word in err
    assert not out.exists()
    with pytest.raises(ParameterError, match="cap of 10"):
        animate_arm(short, out, stop=4.0, fps=20, max_frames=10)


def test_interrupted_animation_leaves_no_file(short, tmp_path):
    from tacitarm.plots.animation import animate_arm

    def stop(done, total):
        if done == 2:
            raise KeyboardInterrupt

    out = tmp_path / "a.gif"
    with pytest.raises(KeyboardInterrupt):
        animate_arm(short, out, stop=1.0, fps=5, progress=stop)
    assert list(tmp_path.iterdir()) == []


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
