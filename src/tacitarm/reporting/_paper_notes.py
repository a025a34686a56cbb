"""The one-line note of each figure of the report: what matches the paper's figure, and what not.

Part of :mod:`tacitarm.reporting.paper`, which re-exports :func:`figure_notes`.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from tacitarm.experiments.claims import VERDICTS, Claim
from tacitarm.paper import PAPER_DURATION, START_POSTURE
from tacitarm.paper import published as paper

log = logging.getLogger("tacitarm.reporting.paper")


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
        From :func:`tacitarm.experiments.paper_runs.run_paper`.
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
