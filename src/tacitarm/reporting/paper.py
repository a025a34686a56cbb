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
import logging
import subprocess
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from tacitarm._io import write_text
from tacitarm._version import __version__
from tacitarm.experiments.claims import (
    CEREBELLAR_CLAIM_IDS,
    CONTRAST_CLAIM_IDS,
    VERDICTS,
    Claim,
    Unchecked,
)
from tacitarm.reporting._paper_html import (
    _cerebellar_html,
    _contrasts_html,
    _e,
    _table1_html,
    _table2_html,
    _verdict_html,
)
from tacitarm.reporting._paper_notes import figure_notes
from tacitarm.reporting.text import claims_summary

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
        ``"fig3" -> [paths]`` from :func:`~tacitarm.reporting.figures.make_figures`;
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
        f"<p class='summary'>{_e(claims_summary(claims, name_failing=False))}.",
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
