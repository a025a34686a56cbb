"""The report's tables as HTML: Tables 1 and 2 beside the paper's, the contrasts, the patients.

Part of :mod:`tacitarm.reporting.paper` (:func:`~tacitarm.reporting.paper.write_report`).
"""

from __future__ import annotations

import html
import math
from typing import Any

from tacitarm.experiments.claims import interaction_cancelled
from tacitarm.experiments.contrasts import CONTROLLER_LABELS, LEARN_FRACTION
from tacitarm.paper import PAPER_MASS_SCALE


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
