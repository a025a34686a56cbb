"""One self-contained HTML report: our tables beside the paper's, every figure, every claim."""

from __future__ import annotations

import base64
import html
from pathlib import Path

from tacitarm.experiments.claims import Claim
from tacitarm.experiments.figures import FIGURES

__all__ = ["write_report"]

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


def _pre(text: str) -> str:
    return f"<pre>{html.escape(text)}</pre>"


def write_report(
    path: str | Path,
    *,
    table1_text: str,
    table2_text: str | None,
    figures: dict[str, list[Path]],
    claims: list[Claim],
    settings: dict,
) -> Path:
    """Write the report to ``path`` (HTML, PNG figures embedded) and return the path."""
    path = Path(path)
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        "<title>tacitarm: reproduction of Hayashibe &amp; Shimoda (2014)</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em}"
        "pre{font-size:12px;overflow-x:auto;background:#f6f6f6;padding:.5em}"
        "td,th{border:1px solid #ccc;padding:4px 8px;vertical-align:top}"
        "table{border-collapse:collapse}.yes{color:#070}.no{color:#a00}"
        "img{max-width:100%}</style></head><body>",
        "<h1>Reproduction of Hayashibe &amp; Shimoda (2014) with tacitarm</h1>",
        f"<p>Settings: {html.escape(str(settings))}. Every number below was computed by "
        "this run; the paper's numbers are quoted beside ours.</p>",
        "<h2>The paper's claims</h2><table><tr><th>claim</th><th>paper</th><th>ours</th>"
        "<th>verdict</th><th>rule</th></tr>",
    ]
    for c in claims:
        verdict = (
            "<span class='yes'>reproduced</span>"
            if c.reproduced
            else ("<span class='no'>not reproduced</span>")
        )
        parts.append(
            f"<tr><td>{html.escape(c.text)}</td><td>{html.escape(c.paper)}</td>"
            f"<td>{html.escape(c.ours)}</td><td>{verdict}</td>"
            f"<td>{html.escape(c.rule)}</td></tr>"
        )
    parts.append("</table>")
    parts += ["<h2>Table 1</h2>", _pre(table1_text)]
    missing = "<p>Not computed (casadi missing).</p>"
    parts += ["<h2>Table 2</h2>", _pre(table2_text) if table2_text else missing]
    parts.append("<h2>Figures</h2>")
    for name in FIGURES:
        pngs = [p for p in figures.get(name, []) if p.suffix == ".png"]
        if not pngs:
            continue
        data = base64.b64encode(pngs[0].read_bytes()).decode("ascii")
        parts.append(f"<h3>{name}</h3><p>{html.escape(_CAPTIONS[name])}</p>"
                     f"<img alt='{name}' src='data:image/png;base64,{data}'>")  # fmt: skip
    parts.append("</body></html>")
    path.write_text("\n".join(parts), encoding="utf-8")
    return path
