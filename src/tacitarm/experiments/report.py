"""One self-contained HTML report: our tables beside the paper's, every figure, every claim.

The page opens with a one-line summary of the verdicts ("N of M claims
reproduced, K marginal, J not reproduced"), names the claims that fail, shows
how the runs were made (settings, package version, git commit, date), and
gives each figure a one-line note, computed from the runs, of what matches the
paper's figure and what does not. Where the contrast with feedback-error
learning and the cerebellar patient scale were run, each gets a compact table
and their claims join the others.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import logging
import math
import subprocess
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tacitarm._io import write_text
from tacitarm._version import __version__
from tacitarm.experiments.claims import (
    CEREBELLAR_CLAIM_IDS,
    CONTRAST_CLAIM_IDS,
    VERDICTS,
    Claim,
    Unchecked,
    interaction_cancelled,
    summary,
)
from tacitarm.experiments.contrasts import CONTROLLER_LABELS, LEARN_FRACTION
from tacitarm.paper import PAPER_DURATION, PAPER_MASS_SCALE, START_POSTURE
from tacitarm.paper import published as paper

__all__ = ["figure_notes", "git_commit", "provenance", "write_report"]

log = logging.getLogger(__name__)

_CAPTIONS = {
    "fig3": "Fig. 3: endpoint trajectories, PD (cool) and tacit (jet), coloured by time.",
    "fig4": "Fig. 4: phase portraits of shoulder, elbow and wrist, PD (top), tacit (bottom).",
    "fig5": "Fig. 5: shoulder against elbow angle, both loads; r: the last cycle's correlation.",
    "fig6": "Fig. 6: C times the integral of the wrist's feedback torque (not applied by PD).",
    "fig7": "Fig. 7: tacit with 0.5 kg, per cycle: error, energy (total/FF/FB), per joint.",
    "fig8": "Fig. 8: the same for PD feedback with 0.5 kg.",
    "fig9": "Fig. 9: multidirectional reaching, three lines 60 degrees apart, each learned "
    "from the centre, with the last cycle's error and energy.",
}

#: Which claims each figure shows.
_FIGURE_CLAIMS = {
    "fig3": ("tacit-error-below-pd", "tacit-error-falls-pd-flat"),
    "fig4": ("toward-neutral-posture",),
    "fig5": ("synergy-correlation", "phase-form-similar-across-loads"),
    "fig6": ("ff-pattern-converges",),
    "fig7": (
        "fb-share-0.5kg",
        "ff-share-0.5kg",
        "joint-energy-shift",
        "tacit-energy-minimized",
        "tacit-less-energy-than-pd-0.5kg",
    ),
    "fig8": ("pd-energy-constant", "tacit-less-energy-than-pd-0.5kg"),
    "fig9": ("direction2-most-energy", "direction2-converges", "ff-fb-shift-everywhere"),
}

_STYLE = (
    "body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em;line-height:1.35}"
    "table{border-collapse:collapse;width:100%;table-layout:fixed;margin:.5em 0 1em}"
    "td,th{border:1px solid #ccc;padding:3px 6px;vertical-align:top;text-align:left;"
    "overflow-wrap:anywhere;word-break:break-word;font-size:13px}"
    "th{background:#f0f0f0}td.num{text-align:right;font-variant-numeric:tabular-nums}"
    "small{color:#666}pre{white-space:pre-wrap;overflow-wrap:anywhere;font-size:12px;"
    "background:#f6f6f6;padding:.5em}"
    ".reproduced{color:#070}.marginal{color:#a60}.not-reproduced{color:#a00;font-weight:bold}"
    ".summary{font-size:1.15em;padding:.5em;border-left:4px solid #888;background:#fafafa}"
    "img{max-width:100%;height:auto}.note{font-style:italic}"
)


def git_commit(folder: str | Path | None = None) -> str | None:
    """The git commit of ``folder`` (default: the package's), or ``None`` where there is none.

    ``git rev-parse HEAD`` run in the folder; any failure (no git, not a
    repository, a timeout) gives ``None``. A working tree with uncommitted
    changes to tracked files is marked ``" (with uncommitted changes)"``.
    """
    folder = Path(__file__).resolve().parent if folder is None else Path(folder)
    try:
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=folder, capture_output=True, text=True, timeout=10
        )
        if head.returncode != 0 or not head.stdout.strip():
            return None
        sha = head.stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=folder,
            capture_output=True,
            text=True,
            timeout=10,
        )
        if dirty.returncode == 0 and dirty.stdout.strip():
            sha += " (with uncommitted changes)"
        return sha
    except (OSError, subprocess.SubprocessError):
        return None


def provenance() -> dict[str, str]:
    """Package version, git commit (or "none") and the date, as shown on the report."""

    return {
        "tacitarm version": __version__,
        "git commit": git_commit() or "none (not a git checkout)",
        "date": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
    }


def _e(x: Any) -> str:
    return html.escape(str(x))


def _verdict_html(verdict: str) -> str:
    return f"<span class='{verdict.replace(' ', '-')}'>{_e(verdict)}</span>"


def _fmt(x: Any, fmt: str) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return format(x, fmt)


def _table1_html(tab1: Any) -> list[str]:
    """Table 1 as HTML tables, one per load: our value over the paper's."""
    cols = (
        ("pd", "error_rms_m", ".3f", "PD error [m]"),
        ("pd", "energy_j", ".2f", "PD energy [J]"),
        ("tacit", "error_rms_m", ".3f", "tacit error [m]"),
        ("tacit", "energy_j", ".2f", "tacit energy [J]"),
        ("tacit", "energy_ff_j", ".2f", "tacit FF [J]"),
        ("tacit", "energy_fb_j", ".2f", "tacit FB [J]"),
        ("high_gain_pd", "error_rms_m", ".3f", "HG error [m]"),
        ("high_gain_pd", "energy_j", ".2f", "HG energy [J]"),
    )
    by = {(r["load_kg"], r["time_s"], r["controller"]): r for r in tab1.rows}
    out = ["<p>Each cell: ours, with the paper's value below it.</p>"]
    for load in sorted({r["load_kg"] for r in tab1.rows}):
        heads = "".join(f"<th>{_e(c[3])}</th>" for c in cols)
        out.append(
            f"<h3>{load:g} kg (as stated; simulated {load * PAPER_MASS_SCALE:g} kg)</h3>"
            f"<table><tr><th>t [s]</th>{heads}</tr>"
        )
        for t in sorted({r["time_s"] for r in tab1.rows}):
            cells = []
            for ctrl, key, fmt, _ in cols:
                r = by.get((load, t, ctrl), {})
                cells.append(
                    f"<td class='num'>{_fmt(r.get(key), fmt)}<br>"
                    f"<small>{_fmt(r.get('paper_' + key), fmt)}</small></td>"
                )
            out.append(f"<tr><td class='num'>{t:g}</td>{''.join(cells)}</tr>")
        out.append("</table>")
    return out


def _table2_html(tab2: Any) -> list[str]:
    heads = (
        "load [kg]",
        "error ours [m]",
        "error paper [m]",
        "energy ours [J]",
        "energy paper [J]",
        "optimal motion [J]",
        "tacit at 70 s [J]",
    )
    out = [
        "<p>The optimal torques replayed as feedforward, with the paper's gains as feedback "
        "about the optimal orbit; 'optimal motion' is the energy of the optimum itself.</p>",
        "<table><tr>" + "".join(f"<th>{h}</th>" for h in heads) + "</tr>",
    ]
    for r in tab2.rows:
        vals = (
            f"{r['load_kg']:g}",
            _fmt(r.get("error_rms_m"), ".4f"),
            _fmt(r.get("paper_error_rms_m"), ".3f"),
            _fmt(r.get("energy_j"), ".2f"),
            _fmt(r.get("paper_energy_j"), ".2f"),
            _fmt(r.get("optimum_energy_j"), ".2f"),
            _fmt(r.get("tacit_energy_j"), ".2f"),
        )
        out.append("<tr>" + "".join(f"<td class='num'>{x}</td>" for x in vals) + "</tr>")
    out.append("</table>")
    return out


def _contrasts_html(con: Any) -> list[str]:
    """The contrast with FEL: one row per controller and load, at the last cycle."""

    heads = (
        "controller",
        "load [kg]",
        "final error [m]",
        "final energy [J]",
        "FB share",
        "cycles to learn",
    )
    st = con.settings
    out = [
        f"<p>PD, tacit learning and feedback-error learning (FEL) over {st['duration']:g} s "
        f"each ({_e(st['engine'])}, {_e(st['integrator'])}, dt {st['dt']:g} s); FEL (a) tracks "
        "a joint plan made by inverse kinematics with a null-space pull to the neutral "
        "posture, FEL (b) the minimum-energy periodic optimum. Final: the last cycle; "
        f"cycles to learn: until the error stays within {LEARN_FRACTION:.0%} of the way from "
        "the first cycle's error to the final one.</p>",
        "<table><colgroup><col style='width:34%'><col span='5'></colgroup><tr>"
        + "".join(f"<th>{h}</th>" for h in heads)
        + "</tr>",
    ]
    for r in con.rows:
        vals = (
            f"{r['load_kg']:g}",
            _fmt(r.get("error_rms_m"), ".4f"),
            _fmt(r.get("energy_j"), ".2f"),
            _fmt(100 * r["share_fb"] if r.get("share_fb") is not None else None, ".1f") + " %",
            "-" if r.get("cycles_to_learn") is None else str(r["cycles_to_learn"]),
        )
        label = CONTROLLER_LABELS.get(r["controller"], r["controller"])
        out.append(
            f"<tr><td>{_e(label)}</td>"
            + "".join(f"<td class='num'>{_e(x)}</td>" for x in vals)
            + "</tr>"
        )
    out.append("</table>")
    if con.notes:
        out.append("<p><small>" + "; ".join(_e(n) for n in con.notes) + ".</small></p>")
    return out


def _cerebellar_html(cb: Any) -> list[str]:
    """The impairment scale: one row per learning level, at the last cycle."""
    heads = (
        "C / C<sub>paper</sub>",
        "error [mm]",
        "energy [J]",
        "FF share",
        "path deviation",
        "shoulder-elbow r",
        "FF cancels interaction (sh / el)",
        "FF mean / gravity (sh / el)",
        "muscle vs -interaction r (sh / el)",
    )
    st = cb.settings
    out = [
        f"<p>Tacit learning with its learning gain C scaled from the paper's "
        f"{st['C_paper_per_s']:g} 1/s (1) down to 0 (feedback only, the 'patient' of Bastian "
        f"et al. 1996); {st['load_kg']:g} kg, {st['duration_s']:g} s each, last cycle. Path "
        "deviation: the hand's largest distance from the target line over the line's length; "
        "FF cancels interaction: 1 - var(interaction + FF) / var(interaction); FF mean / "
        "gravity: the mean feedforward over the mean torque that holds the arm against "
        "gravity.</p>",
        "<table><tr>" + "".join(f"<th>{h}</th>" for h in heads) + "</tr>",
    ]

    def pair(a: Any, b: Any, fmt: str) -> str:
        return f"{_fmt(a, fmt)} / {_fmt(b, fmt)}"

    def ratio(a: float, b: float) -> float | None:
        return None if b == 0 or not math.isfinite(a / b) else a / b

    for r in cb.rows:
        level = float(r["level"])
        try:
            cancelled = interaction_cancelled(cb, level)
        except (KeyError, IndexError, ValueError):
            cancelled = {}
        c_sh, c_el = (cancelled.get(j) for j in ("shoulder", "elbow"))
        vals = (
            f"{level:g}",
            _fmt(1e3 * r["error_rms_m"], ".0f"),
            _fmt(r["energy_j"], ".2f"),
            _fmt(100 * r["share_ff"], ".0f") + " %",
            _fmt(100 * r["path_deviation"], ".1f") + " %",
            _fmt(r["correlation"], "+.2f"),
            pair(
                None if c_sh is None else 100 * c_sh, None if c_el is None else 100 * c_el, "+.1f"
            )
            + " %",
            pair(
                ratio(r["ff_mean_shoulder_nm"], r["gravity_hold_shoulder_nm"]),
                ratio(r["ff_mean_elbow_nm"], r["gravity_hold_elbow_nm"]),
                ".2f",
            ),
            pair(
                r["muscle_vs_interaction_corr_shoulder"],
                r["muscle_vs_interaction_corr_elbow"],
                "+.2f",
            ),
        )
        out.append("<tr>" + "".join(f"<td class='num'>{_e(x)}</td>" for x in vals) + "</tr>")
    out.append("</table>")
    return out


def _last_cycle(res) -> slice:
    per = round(res.task.period / res.dt)
    k = res.t.shape[0] // per
    return slice((k - 1) * per, k * per)


def _vs_paper(ours: float, theirs: float, unit: str) -> str:
    return f"{ours:.3g} {unit} (paper {theirs:.3g} {unit}, x{ours / theirs:.2f})"


def _close(ours: float, theirs: float, tol: float = 0.10) -> bool:
    return abs(ours / theirs - 1.0) <= tol


def _note(matches: Sequence[str], differs: Sequence[str], extra: str = "") -> str:
    """ "Matches: ... Differs: ..." from computed findings."""
    text = ("Matches: " + "; ".join(matches) + ". ") if matches else "Matches: none of these. "
    text += ("Differs: " + "; ".join(differs) + ".") if differs else "Differs: none of these."
    return text + (f" {extra}" if extra else "")


def _claim_finding(c: Claim | None, what: str, matches: list[str], differs: list[str]) -> None:
    if c is None:
        return
    (differs if c.verdict == VERDICTS[2] else matches).append(f"{what} ({c.verdict}: {c.ours})")


def _note_fig3(runs) -> str:
    m = runs.metrics
    p = paper.TABLE1
    matches, differs = [], []
    for load in (0.0, 0.5):
        for ctrl in ("pd", "tacit"):
            ours = float(m[(ctrl, load)].error_rms[-1])
            ref = (
                p[load][PAPER_DURATION][ctrl][0]
                if ctrl == "pd"
                else p[load][PAPER_DURATION][ctrl][0][0]
            )
            text = f"{ctrl} at {load:g} kg ends at {_vs_paper(ours, ref, 'm')}"
            (matches if _close(ours, ref) else differs).append(text)
    for load in (0.0, 0.5):
        tc, pd = m[("tacit", load)].error_rms, m[("pd", load)].error_rms
        text = f"at {load:g} kg tacit's path closes on the line ({tc[0]:.3f} -> {tc[-1]:.3f} m)"
        text += f" while PD's stays off it ({pd[-1]:.3f} m)"
        (matches if tc[-1] < tc[0] / 2 and tc[-1] < pd[-1] else differs).append(text)
    return _note(
        matches, differs, "(last-cycle RMS error; within 10 % of Table 1 counts as a match)"
    )


def _note_fig4(runs, claims: Mapping[str, Claim]) -> str:

    neutral = np.asarray(START_POSTURE)
    res = runs.results[("tacit", 0.5)]
    per = round(res.task.period / res.dt)
    d = [
        float(np.degrees(np.linalg.norm(q - neutral, axis=1).mean()))
        for q in (res.q[2 * per : 3 * per], res.q[_last_cycle(res)])
    ]
    matches, differs = [], []
    text = f"tacit's mean distance from (0, 90, 0) deg goes {d[0]:.0f} -> {d[1]:.0f} deg (0.5 kg)"
    (matches if d[1] < d[0] else differs).append(text)
    _claim_finding(
        claims.get("toward-neutral-posture"), "tacit nearer neutral than PD", matches, differs
    )
    return _note(matches, differs, "The paper gives no numbers for the portraits' shapes.")


def _note_fig5(runs, claims: Mapping[str, Claim]) -> str:
    matches, differs = [], []
    _claim_finding(claims.get("synergy-correlation"), "correlation", matches, differs)
    _claim_finding(
        claims.get("phase-form-similar-across-loads"), "phase form across loads", matches, differs
    )
    return _note(matches, differs)


def _note_fig6(runs, claims: Mapping[str, Claim]) -> str:
    matches, differs = [], []
    _claim_finding(
        claims.get("ff-pattern-converges"),
        "tacit's FF torque settles into a fixed within-cycle shape",
        matches,
        differs,
    )
    res = runs.results[("pd", 0.5)]
    per = round(res.task.period / res.dt)
    integral = res.feedback_integral()[:, 2]
    drift = float(integral[-1] - integral[-1 - per])
    return _note(
        matches,
        differs,
        f"PD's wrist integral (computed, not applied) still changes by {drift:+.3f} N m s per "
        "cycle at the end.",
    )


def _note_fig7(runs, claims: Mapping[str, Claim]) -> str:
    m = runs.metrics[("tacit", 0.5)]
    p = paper.TABLE1[0.5][PAPER_DURATION]["tacit"]
    matches, differs = [], []
    for name, ours, ref, unit in (
        ("error at 70 s", float(m.error_rms[-1]), p[0][0], "m"),
        ("energy at 70 s", float(m.energy[-1]), p[1][0], "J"),
        ("FF energy at 70 s", float(m.energy_ff[-1]), p[2][0], "J"),
        ("FB energy at 70 s", float(m.energy_fb[-1]), p[3][0], "J"),
    ):
        (matches if _close(ours, ref) else differs).append(f"{name} {_vs_paper(ours, ref, unit)}")
    for cid, what in (
        ("fb-share-0.5kg", "FB share"),
        ("joint-energy-shift", "elbow up, shoulder down"),
        ("tacit-energy-minimized", "energy minimised"),
        ("tacit-less-energy-than-pd-0.5kg", "tacit below PD's energy"),
    ):
        _claim_finding(claims.get(cid), what, matches, differs)
    return _note(matches, differs, "(within 10 % of Table 1 counts as a match)")


def _note_fig8(runs, claims: Mapping[str, Claim]) -> str:
    m = runs.metrics[("pd", 0.5)]
    p = paper.TABLE1[0.5][PAPER_DURATION]["pd"]
    matches, differs = [], []
    for name, ours, ref, unit in (
        ("error at 70 s", float(m.error_rms[-1]), p[0], "m"),
        ("energy at 70 s", float(m.energy[-1]), p[1], "J"),
    ):
        (matches if _close(ours, ref) else differs).append(f"{name} {_vs_paper(ours, ref, unit)}")
    _claim_finding(claims.get("pd-energy-constant"), "no adaptation", matches, differs)
    return _note(matches, differs, "(within 10 % of Table 1 counts as a match)")


def _note_fig9(runs, claims: Mapping[str, Claim]) -> str:
    matches, differs = [], []
    _claim_finding(
        claims.get("direction2-most-energy"), "direction 2 costs most", matches, differs
    )
    _claim_finding(claims.get("direction2-converges"), "direction 2 converges", matches, differs)
    ms = [m for _, m in runs.directions]
    extra = ""
    if len(ms) >= 3:
        m3 = ms[2]
        j = int(np.argmin(m3.error_rms))
        extra = (
            f"Direction 3 ends at {m3.error_rms[-1]:.3f} m, "
            f"{100 * (m3.error_rms[-1] / m3.error_rms[j] - 1):.0f} % above its lowest "
            f"({m3.error_rms[j]:.3f} m at {m3.t_end[j]:g} s)."
        )
    return _note(matches, differs, extra)


def figure_notes(runs: Any, claims: Sequence[Claim] = ()) -> dict[str, str]:
    """One line per figure: what matches the paper's figure and what does not.

    Parameters
    ----------
    runs : PaperRuns
        From :func:`tacitarm.experiments.figures.run_paper`.
    claims : sequence of Claim
        From :func:`tacitarm.experiments.claims.check_claims`; their verdicts are cited.

    Returns
    -------
    dict
        ``"fig3" -> note``; a figure whose note cannot be computed is left out.
    """
    by = {c.id: c for c in claims}
    builders = {
        "fig3": lambda: _note_fig3(runs),
        "fig4": lambda: _note_fig4(runs, by),
        "fig5": lambda: _note_fig5(runs, by),
        "fig6": lambda: _note_fig6(runs, by),
        "fig7": lambda: _note_fig7(runs, by),
        "fig8": lambda: _note_fig8(runs, by),
        "fig9": lambda: _note_fig9(runs, by),
    }
    notes = {}
    for name, build in builders.items():
        try:
            notes[name] = build()
        except (KeyError, IndexError, ValueError, ZeroDivisionError) as exc:
            log.warning("no note for %s: %s", name, exc)
    return notes


def _cited(by: Mapping[str, Claim], ids: Sequence[str]) -> list[str]:
    """A line of links to the claims ``ids`` that were checked, with their verdicts."""
    cited = [by[i] for i in ids if i in by]
    if not cited:
        return []
    links = "; ".join(
        f"<a href='#{_e(c.id)}'>{_e(c.id)}</a> {_verdict_html(c.verdict)}" for c in cited
    )
    return [f"<p><small>Claims: {links}</small></p>"]


def write_report(
    path: str | Path,
    *,
    table1: Any,
    table2: Any | None,
    figures: Mapping[str, Sequence[Path]],
    claims: Sequence[Claim],
    settings: Mapping[str, Any],
    notes: Mapping[str, str] | None = None,
    unchecked: Sequence[Unchecked] = (),
    table2_missing: str = "Not computed (casadi is not installed).",
    info: Mapping[str, str] | None = None,
    contrasts: Any | None = None,
    cerebellar: Any | None = None,
) -> Path:
    """Write the report to ``path`` (HTML, PNG figures embedded) and return the path.

    The file is written under a temporary name and renamed when complete.

    Parameters
    ----------
    path : str or Path
        The HTML file.
    table1 : Table1
        From :func:`tacitarm.experiments.table1.table1` (or ``tabulate``).
    table2 : Table2 or None
        From :func:`tacitarm.experiments.table2.table2`; ``None`` prints ``table2_missing``.
    figures : mapping
        ``"fig3" -> [paths]`` from :func:`~tacitarm.experiments.figures.make_figures`;
        the first PNG of each is embedded.
    claims : sequence of Claim
        From :func:`~tacitarm.experiments.claims.check_claims`.
    settings : mapping
        How the runs were made, shown as a table.
    notes : mapping, optional
        ``"fig3" -> one-line note`` (see :func:`figure_notes`).
    unchecked : sequence of Unchecked
        Claims that could not be checked, listed with the reason.
    table2_missing : str
        What to say in place of Table 2 when it is ``None``.
    info : mapping, optional
        Version, commit and date; :func:`provenance` by default.
    contrasts : Contrasts, optional
        From :func:`tacitarm.experiments.contrasts.contrasts`: a table of the
        contrast with feedback-error learning (left out when ``None``).
    cerebellar : CerebellarResult, optional
        From :func:`tacitarm.experiments.cerebellar.cerebellar`: a table of the
        cerebellar patient scale (left out when ``None``).
    """
    info = provenance() if info is None else dict(info)
    notes = dict(notes or {})
    failing = [c for c in claims if c.verdict == VERDICTS[2]]
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        "<meta name='viewport' content='width=device-width, initial-scale=1'>",
        "<title>tacitarm: reproduction of Hayashibe &amp; Shimoda (2014)</title>",
        f"<style>{_STYLE}</style></head><body>",
        "<h1>Reproduction of Hayashibe &amp; Shimoda (2014) with tacitarm</h1>",
        f"<p class='summary'>{_e(summary(claims, name_failing=False))}.",
    ]
    if failing:
        parts.append(
            " Not reproduced: "
            + "; ".join(f"<a href='#{_e(c.id)}'>{_e(c.text)}</a>" for c in failing)
            + "."
        )
    parts.append("</p>")
    if unchecked:
        parts.append(
            "<p>Not checked: "
            + "; ".join(f"{_e(u.text)} ({_e(u.reason)})" for u in unchecked)
            + ".</p>"
        )
    parts.append(
        "<p>Every number below was computed by this run; the paper's numbers are quoted beside "
        "ours. A claim is <span class='reproduced'>reproduced</span> when its rule holds by at "
        "least its margin, <span class='marginal'>marginal</span> when it holds by less, and "
        "<span class='not-reproduced'>not reproduced</span> when it fails.</p>"
    )
    parts.append(
        "<h2>Settings</h2><table><colgroup><col style='width:30%'><col></colgroup>"
        "<tr><th>setting</th><th>value</th></tr>"
    )
    for key, value in {**info, **settings}.items():
        parts.append(f"<tr><td>{_e(key)}</td><td>{_e(value)}</td></tr>")
    parts.append("</table>")
    parts.append(
        "<h2>The paper's claims</h2><table><colgroup><col style='width:21%'>"
        "<col style='width:18%'><col style='width:24%'><col style='width:10%'>"
        "<col style='width:27%'></colgroup><tr><th>claim</th><th>paper</th><th>ours</th>"
        "<th>verdict</th><th>rule</th></tr>"
    )
    for c in claims:
        parts.append(
            f"<tr id='{_e(c.id)}'><td>{_e(c.text)}<br><small>{_e(c.id)}</small></td>"
            f"<td>{_e(c.paper)}</td><td>{_e(c.ours)}</td><td>{_verdict_html(c.verdict)}</td>"
            f"<td>{_e(c.rule)}</td></tr>"
        )
    parts.append("</table>")
    parts += ["<h2>Table 1</h2>", *_table1_html(table1)]
    parts.append("<h2>Table 2</h2>")
    parts += _table2_html(table2) if table2 is not None else [f"<p>{_e(table2_missing)}</p>"]
    by = {c.id: c for c in claims}
    if contrasts is not None:
        parts += ["<h2 id='contrasts'>Contrast with feedback-error learning</h2>"]
        parts += _contrasts_html(contrasts)
        parts += _cited(by, CONTRAST_CLAIM_IDS)
    if cerebellar is not None:
        parts += ["<h2 id='cerebellar'>The cerebellar patient: learning impaired by degrees</h2>"]
        parts += _cerebellar_html(cerebellar)
        parts += _cited(by, CEREBELLAR_CLAIM_IDS)
    parts.append("<h2>Figures</h2>")
    for name, paths in figures.items():
        pngs = [Path(p) for p in paths if Path(p).suffix == ".png"]
        if not pngs:
            continue
        data = base64.b64encode(pngs[0].read_bytes()).decode("ascii")
        parts.append(f"<h3>{_e(name)}</h3><p>{_e(_CAPTIONS.get(name, name))}</p>")
        if name in notes:
            parts.append(f"<p class='note'>{_e(notes[name])}</p>")
        parts += _cited(by, _FIGURE_CLAIMS.get(name, ()))
        parts.append(f"<img alt='{_e(name)}' src='data:image/png;base64,{data}'>")
    parts.append("</body></html>")
    path = Path(path)
    write_text(path, "\n".join(parts) + "\n")
    return path
