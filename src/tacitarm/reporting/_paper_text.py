"""Text layouts of the paper's tables: Table 1, Table 2, the engines, the contrasts, the patient.

Each function takes an experiment's result (data only) and returns the
fixed-width text that ``tacitarm reproduce`` prints and writes; numbers are
written by ``cell`` (a missing or non-finite
value as a marker, never as a number).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from tacitarm.experiments.cerebellar import BASTIAN_JOINTS, CerebellarResult
from tacitarm.experiments.contrasts import CONTROLLER_LABELS, LEARN_FRACTION, Contrasts
from tacitarm.experiments.engines import (
    FULL_GRID,
    PAPER_SETTING,
    EnginesResult,
    paper_value,
    table1_cells,
)
from tacitarm.experiments.table1 import Table1
from tacitarm.experiments.table2 import Table2
from tacitarm.paper import PAPER_DURATION, PAPER_LOADS, PAPER_MASS_SCALE
from tacitarm.paper import published as paper
from tacitarm.reporting._format import cell

__all__ = ["cerebellar_text", "contrasts_text", "engines_text", "table1_text", "table2_text"]


def table1_text(result: Table1) -> str:
    """The paper's layout: per load, per time, our values, the paper's and their ratio."""
    st = result.settings
    lines = [
        "Table 1: endpoint RMS error [m] and energy [J] in one cycle of reaching "
        f"(engine {st['engine']}, {st['integrator']}, dt {st['dt']:g} s, "
        f"centres of mass {st['com']}, energy reading {st['energy']}).",
        "Variabilities |x_k - x_(k-1)| in parentheses; 'ratio' is ours / paper's.",
        "",
    ]
    header = f"{'t [s]':>6} {'':6} " + " ".join(
        f"{title:>{width}}" + (" |" if bar else "") for _, _, _, _, width, title, bar in _COLUMNS
    )
    by = {(r["load_kg"], r["time_s"], r["controller"]): r for r in result.rows}
    for load in PAPER_LOADS:
        lines += [f"{load:g} kg (as stated; simulated {load * PAPER_MASS_SCALE:g} kg)", header]
        for t in paper.TABLE1_TIMES:
            for kind in ("ours", "paper", "ratio"):
                cells = []
                for ctrl, key, var, fmt, width, _, bar in _COLUMNS:
                    r = by[(load, t, ctrl)]
                    cells.append(
                        f"{_table1_cell(r, kind, key, var, fmt):>{width}}" + (" |" if bar else "")
                    )
                lines.append(
                    f"{(f'{t:g}' if kind == 'ours' else ''):>6} {kind:6} " + " ".join(cells)
                )
        tc70 = by[(load, PAPER_DURATION, "tacit")]
        ref = paper.FINAL_SHARES[load]
        lines.append(
            f"  tacit at 70 s: FF share {100 * tc70['share_ff']:.1f} % (paper "
            f"{100 * ref['ff']:.0f} %), FB share {100 * tc70['share_fb']:.1f} % "
            f"(paper {100 * ref['fb']:.0f} %)"
        )
        lines.append("")
    return "\n".join(lines)


#: (controller, value key, variability key, format, width, title, bar after)
_COLUMNS = (
    ("pd", "error_rms_m", None, ".3f", 8, "PD err", False),
    ("pd", "energy_j", None, ".2f", 7, "PD E", True),
    ("tacit", "error_rms_m", "error_var_m", ".3f", 17, "Tacit err", False),
    ("tacit", "energy_j", "energy_var_j", ".2f", 15, "Tacit E", False),
    ("tacit", "energy_ff_j", "energy_ff_var_j", ".2f", 14, "FF", False),
    ("tacit", "energy_fb_j", "energy_fb_var_j", ".2f", 14, "FB", True),
    ("high_gain_pd", "error_rms_m", None, ".3f", 7, "HG err", False),
    ("high_gain_pd", "energy_j", None, ".2f", 7, "HG E", False),
)


def _table1_cell(row: dict, kind: str, key: str, var: str | None, fmt: str) -> str:
    """One cell: our value, the paper's (with variabilities) or their ratio."""
    if kind == "ratio":
        a, b = row[key], row[f"paper_{key}"]
        ok = a is not None and b is not None and b != 0
        return cell(a / b if ok else None, ".2f", "-")
    prefix = "" if kind == "ours" else "paper_"
    text = cell(row[prefix + key], fmt, "-")
    if var is not None:
        vfmt = ".4f" if key == "error_rms_m" else ".2f"
        text += f" ({cell(row[prefix + var], vfmt, '-')})"
    return text


def table2_text(result: Table2) -> str:
    """A short table in the paper's layout, with ours beside theirs."""
    st = result.settings
    lines = [
        "Table 2: endpoint error [m] and energy [J] of model-based minimum-energy control "
        f"({st['n_intervals']} intervals, cost {st['cost']}, tracking {st['tracking']}; "
        "optimal torques replayed as feedforward with the paper's gains as feedback about the "
        f"optimal orbit, last of {st['cycles']} cycles).",
        f"{'load':>6} | {'error ours':>10} {'paper':>6} | {'energy ours':>11} {'paper':>6} "
        f"{'ratio':>6} | {'optimum':>8} {'tacit 70 s':>10} | {'eq.1 err':>8} {'eq.1 E':>8} | "
        f"{'solve [s]':>9} {'iter':>5}",
    ]
    for r in result.rows:
        lines.append(
            f"{r['load_kg']:>4g}kg | {r['error_rms_m']:>10.4f} "
            f"{r['paper_error_rms_m']:>6.3f} | "
            f"{r['energy_j']:>11.2f} {r['paper_energy_j']:>6.2f} "
            f"{r['energy_j'] / r['paper_energy_j']:>6.2f} | {r['optimum_energy_j']:>8.2f} "
            f"{r['tacit_energy_j']:>10.2f} | {r['neutral_feedback_error_rms_m']:>8.4f} "
            f"{r['neutral_feedback_energy_j']:>8.2f} | {r['solve_time_s']:>9.2f} "
            f"{r['iterations']:>5d}"
        )
    lines.append(
        "'optimum' is the energy of the optimal motion itself; 'energy ours' that of the "
        "replay, feedback included; 'eq.1' the replay with eq. 1 about the neutral posture "
        "(as for PD), which does not hold the arm on the orbit."
    )
    return "\n".join(lines)


def engines_text(result: EnginesResult) -> str:
    """One line per setting: the six energies, each with its ratio to the paper's."""
    cells = table1_cells()
    width = 16
    head = (
        f"{'setting':<34}"
        + "".join(f"{_SHORT[c] + f' {ld:g} kg':>{width}}" for c, ld in cells)
        + f"{'worst':>9}"
    )
    lines = [
        "Table 1's six runs on each engine: last-cycle energy [J] at "
        f"{PAPER_DURATION:g} s (ours / paper's in parentheses), energy reading "
        f"{result.settings['energy']}, centres of mass {result.settings['com']}.",
        f"'{PAPER_SETTING}' is ODE's world stepper at ODE's defaults (ERP 0.2, CFM 1e-10) "
        "and the paper's step: the paper's engine with the paper's parameters. 'worst' is "
        "the largest |ours / paper's - 1|.",
        "",
        head,
        f"{'paper (Table 1)':<34}"
        + "".join(f"{paper_value(c, ld)[1]:>{width}.2f}" for c, ld in cells),
    ]
    notes = []
    for label in result.labels():
        rows = result.setting_rows(label)
        first = rows[0]
        if first["status"] in ("skipped", "refused"):
            lines.append(f"{label:<34}  {first['status']} (see below)")
            notes.append(f"{label}: {first['status']}: {first['reason']}")
            continue
        text = []
        for r in rows:
            if r["status"] == "ok":
                text.append(f"{r['energy_j']:.2f} ({r['energy_ratio']:.2f})")
            else:
                text.append(f"diverged {r['t_stop_s']:g} s")
                notes.append(
                    f"{label}, {r['controller']} {r['load_kg']:g} kg: diverged at "
                    f"{r['t_stop_s']:g} s ({r['reason']})"
                )
        worst = _percent(result.worst_deviation, label, "-")
        lines.append(f"{label:<34}" + "".join(f"{t:>{width}}" for t in text) + f"{worst:>9}")
    lines.append("")
    if PAPER_SETTING in result.labels():
        paper_dev = _percent(result.worst_deviation, PAPER_SETTING)
        lines.append(
            f"At '{PAPER_SETTING}' the largest deviation from the paper's energies is {paper_dev}."
        )
    if FULL_GRID[0].label in result.labels() and PAPER_SETTING in result.labels():
        agree = _percent(result.agreement, PAPER_SETTING)
        lines.append(
            f"'{PAPER_SETTING}' against '{FULL_GRID[0].label}': largest difference {agree}."
        )
    lines += notes
    return "\n".join(lines)


_SHORT = {"pd": "PD", "tacit": "tacit", "high_gain_pd": "HG"}


def _percent(
    fn: Callable[[str], float], label: str, missing: str = "not computed (a run is missing)"
) -> str:
    """``fn(label)`` (a fraction) as a percentage, or ``missing`` when it is not finite."""
    x = fn(label)
    return missing if not math.isfinite(x) else f"{100 * x:.2f} %"


def contrasts_text(result: Contrasts) -> str:
    """Per load, one line per controller: error, energy, FB share, learning speed."""
    st = result.settings
    lines = [
        f"Contrasts: PD, tacit learning and feedback-error learning over {st['duration']:g} s "
        f"(engine {st['engine']}, {st['integrator']}, dt {st['dt']:g} s, energy "
        f"{st['energy']}).",
        "err/E: per-cycle RMS error [m] and energy [J], first and last cycle; FB: feedback "
        "share of the energy in the last cycle;",
        f"learn: cycles until the error stays within {LEARN_FRACTION:.0%} of the way from "
        f"the first to the final value; 10%: until it stays within {LEARN_FRACTION:.0%} of "
        "the final value.",
        "",
    ]
    head = (
        f"  {'controller':31} {'err 1':>7} {'err end':>8} {'E 1':>7} {'E end':>7} "
        f"{'FB':>6} {'learn':>6} {'10%':>5}"
    )
    for load in result.loads:
        lines += [f"{load:g} kg (as stated; simulated {PAPER_MASS_SCALE * load:g} kg)", head]
        for c in result.controllers:
            r = result.row(c, load)
            lines.append(
                f"  {CONTROLLER_LABELS[c]:31} {r['error_first_m']:7.4f} "
                f"{r['error_rms_m']:8.4f} {r['energy_first_j']:7.2f} {r['energy_j']:7.2f} "
                f"{100 * r['share_fb']:5.1f}% {cell(r['cycles_to_learn'], '', '-'):>6} "
                f"{cell(r['cycles_within_10pct'], '', '-'):>5}"
            )
        lines.append("")
    for key, d in sorted(result.settings.get("desired", {}).items()):
        lines.append(f"desired trajectory {key}: {d}")
    lines += [f"note: {n}" for n in result.notes]
    return "\n".join(lines).rstrip() + "\n"


def cerebellar_text(result: CerebellarResult) -> str:
    """A table across the impairment scale, last cycle of each level."""
    st = result.settings
    lines = [
        "The cerebellar patient: tacit learning with C scaled from the paper's "
        f"{st['C_paper_per_s']:g} 1/s (level 1) down to 0 (feedback only); load "
        f"{st['load_kg']:g} kg, {st['duration_s']:g} s on {st['engine']} "
        f"({st['integrator']}); last whole cycle of each run.",
        f"{'level':>5} {'C[1/s]':>6} | {'err[mm]':>7} {'E[J]':>6} {'FF%':>4} | "
        f"{'dev%':>5} {'len':>5} {'str':>5} | {'r_se':>5} {'PC1se':>5} {'PC1q':>5} "
        f"{'PC1tau':>6} | {'Irms sh':>7} {'el':>5} | {'mus~-I sh':>9} {'el':>5} | "
        f"{'FFosc/I sh':>10} {'el':>5} | {'FFmean/g sh':>11} {'el':>5} | status",
    ]

    def ratio(a, b):
        return float("nan") if a is None or b in (None, 0.0) else a / b

    sh, el = BASTIAN_JOINTS
    for r in result.rows:
        osc = {
            j: ratio(r[f"ff_oscillation_rms_{j}_nm"], r[f"interaction_rms_{j}_nm"])
            for j in BASTIAN_JOINTS
        }
        hold = {j: ratio(r[f"ff_mean_{j}_nm"], r[f"gravity_hold_{j}_nm"]) for j in BASTIAN_JOINTS}
        lines.append(
            f"{r['level']:>5.2f} {r['C_per_s']:>6.3f} | {cell(1e3 * r['error_rms_m'], '7.1f')} "
            f"{cell(r['energy_j'], '6.2f')} {cell(100 * r['share_ff'], '4.0f')} | "
            f"{cell(100 * r['path_deviation'], '5.1f')} {cell(r['path_length_ratio'], '5.2f')} "
            f"{cell(r['path_straightness'], '5.3f')} | {cell(r['correlation'], '5.2f')} "
            f"{cell(r['se_angle_explained'], '5.3f')} {cell(r['angle_explained'], '5.3f')} "
            f"{cell(r['torque_explained'], '6.3f')} | "
            f"{cell(r[f'interaction_rms_{sh}_nm'], '7.3f')} "
            f"{cell(r[f'interaction_rms_{el}_nm'], '5.3f')} | "
            f"{cell(r[f'muscle_vs_interaction_corr_{sh}'], '9.2f')} "
            f"{cell(r[f'muscle_vs_interaction_corr_{el}'], '5.2f')} | "
            f"{cell(osc[sh], '10.3f')} {cell(osc[el], '5.3f')} | "
            f"{cell(hold[sh], '11.3f')} {cell(hold[el], '5.3f')} | "
            f"{r['status']}"
        )
    lines += [
        "dev: largest distance of the hand from the target line / line length; len: hand path "
        "length / target path length; str: hand path variance along its own first axis.",
        "r_se: shoulder-elbow angle correlation; PC1se / PC1q / PC1tau: variance fraction of "
        "the first principal component of the shoulder-elbow angles (standardised), all joint "
        "angles and all joint torques.",
        "Irms: RMS of the interaction torque [N m]; mus~-I: correlation of the muscle torque "
        "with -interaction (1: it opposes it in proportion); FFosc/I: within-cycle RMS of the "
        "feedforward over that of the interaction torque (1 would be enough to cancel it); "
        "FFmean/g: mean feedforward over the mean torque that holds the arm against gravity.",
    ]
    return "\n".join(lines)
