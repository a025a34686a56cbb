"""Text layouts of the studies beside the paper.

The sensitivity study, delays and noise, force fields and the model-free baselines.

Each function takes a study's result (data only) and returns the text that
``tacitarm reproduce`` prints and writes; numbers are written by
``cell``.
"""

from __future__ import annotations

import math

import numpy as np

from tacitarm.experiments.forcefield import ForceFieldResult
from tacitarm.experiments.modelfree import ModelFreeReport
from tacitarm.experiments.sensitivity import SensitivityResult
from tacitarm.experiments.sensorimotor import SensorimotorResult
from tacitarm.reporting._format import cell

__all__ = ["forcefield_text", "modelfree_text", "sensitivity_text", "sensorimotor_text"]


def sensitivity_text(result: SensitivityResult) -> str:
    """What moves which cell, the range each cell can reach, and the best setting."""
    st = result.settings
    n_eval = result.X.shape[0]
    lines = [
        f"Sensitivity of Table 1 to the unstated parameters: {result.method}, "
        f"{result.samples} {'base samples' if result.method == 'sobol' else 'trajectories'}, "
        f"{n_eval} settings x 6 runs of {st['duration_s']:g} s, seed {result.seed} "
        f"({st['elapsed_s']:.0f} s).",
        "",
        "Parameters (uniform on the range; nominal = our Table 1):",
    ]
    for p in result.parameters:
        lines.append(
            f"  {p.name:<18} {p.low:<9.4g} to {p.high:<9.4g} [{p.unit}]  nominal "
            f"{p.nominal:g}: {p.description}"
        )
    flags, counts = np.unique(result.flags.astype(str), return_counts=True)
    lines.append(
        "Runs: "
        + ", ".join(f"{n} {f}" for f, n in zip(flags, counts, strict=True))
        + f"; {int(result.kept.sum())} of {n_eval} settings have no flagged run "
        "(flagged runs are left out of their cells' indices by Saltelli block or "
        "Morris trajectory)."
    )
    lines.append("")
    key = "ST" if result.method == "sobol" else "mu*"
    what = (
        "total-order Sobol index ST (first-order S1 in parentheses)"
        if result.method == "sobol"
        else "Morris mu* in the cell's unit (sigma in parentheses)"
    )
    lines.append(f"What moves which cell: {what}; sign = direction (rank correlation).")
    short = [_short(p.name) for p in result.parameters]
    wc = max(len(c.key) for c in result.cells) + 1
    wi = 14 if result.method == "sobol" else 18
    head = f"{'cell':<{wc}}" + "".join(f"{s:>{wi}}" for s in short)
    lines.append(head)
    for c in result.cells:
        idx = result.indices[c.key]
        parts = []
        for p in result.parameters:
            d = idx[p.name]
            sign = "-" if d["rank_corr"] < 0 else "+"
            if result.method == "sobol":
                parts.append(f"{sign}{cell(d['ST'], '.2f')} ({cell(d['S1'], '.2f')})")
            else:
                parts.append(f"{sign}{cell(d['mu_star'], '.2g')} ({cell(d['sigma'], '.2g')})")
        excl = result.excluded[c.key]
        note = f"  [{excl} left out]" if excl else ""
        lines.append(f"{c.key:<{wc}}" + "".join(f"{x:>{wi}}" for x in parts) + note)
    lines.append(f"(largest {key} per cell: " + "; ".join(
        f"{c.controller} {c.load_kg:g}kg {c.time_s:g}s {_qshort(c.quantity)}: "
        f"{_short(result.dominant(c)[0])}"
        for c in result.cells if c.tolerance is not None
    ) + ")")  # fmt: skip
    lines.append("")
    rng = result.ranges()
    best = result.best
    lines.append(
        "Cells beside the paper's: nominal (our Table 1), the range over the kept samples, "
        "and the best setting"
    )
    lines.append(
        f"{'cell':<{wc}}{'paper':>9}{'nominal':>9}{'ratio':>7}{'min':>9}{'max':>9}"
        f"{'reach?':>7}{'best':>9}{'ratio':>7}"
    )
    for j, c in enumerate(result.cells):
        nom = result.nominal[j]
        inside = "yes" if rng[j, 0] <= c.paper <= rng[j, 1] else "no"
        bj = result.Y[best, j] if best is not None else math.nan
        tol = "" if c.tolerance is None else f"  (tol {100 * c.tolerance:.0f} %)"
        lines.append(
            f"{c.key:<{wc}}{c.paper:>9.4g}{nom:>9.4g}{nom / c.paper:>7.3f}{rng[j, 0]:>9.4g}"
            f"{rng[j, 1]:>9.4g}{inside:>7}{bj:>9.4g}{bj / c.paper:>7.3f}{tol}"
        )
    nominal_score = float(result.scores(result.nominal[None, :])[0])
    lines.append("")
    lines.append(
        "Criterion: the largest |ours / paper - 1| / tolerance over the error (5 %) and "
        "total-energy (10 %) cells; <= 1 brings every cell within tolerance."
    )
    lines.append(f"  nominal: {nominal_score:.3f}")
    if best is None:
        lines.append("  no sampled setting ran without a flagged run")
    else:
        vals = result.best_values() or {}
        lines.append(
            f"  best of the kept samples (sample {best}): {result.scores()[best]:.3f}, "
            + ("closes the gap" if result.closes_gap else "does NOT close the gap")
        )
        lines.append("  its setting: " + ", ".join(f"{k} = {x:.4g}" for k, x in vals.items()))
    return "\n".join(lines) + "\n"


def _short(name: str) -> str:
    """A parameter's name shortened to fit a column."""
    return (
        name.replace("com_upper_arm", "com_upper")
        .replace("com_forearm", "com_fore")
        .replace("inertia_scale", "inertia")
        .replace("load_radius", "load_r")
        .replace("damping", "damp")
        .replace("armature", "arm")
        .replace("_shoulder", "_sh")
        .replace("_elbow", "_el")
        .replace("_wrist", "_wr")
    )


def _qshort(q: str) -> str:
    return {"error_rms_m": "err", "energy_j": "E", "energy_ff_j": "FF", "energy_fb_j": "FB"}[q]


def sensorimotor_text(result: SensorimotorResult) -> str:
    """A table of the runs."""
    lines = [
        f"tacit learning at {result.settings['load_kg']:g} kg, "
        f"{result.settings['duration_s']:g} s, paper's gains; last cycle",
        f"{'perturbation':<22}{'seed':>5}{'error [m]':>11}{'energy [J]':>12}"
        f"{'FB share':>10}  class",
    ]
    for r in result.rows:
        label = (
            f"delay {1000 * r['level']:.0f} ms"
            if r["kind"] == "delay"
            else f"noise {100 * r['level']:.0f} %"
        )
        lines.append(
            f"{label:<22}{r['seed']:>5}{r['error_rms_m']:>11.4f}"
            f"{r['energy_j']:>12.2f}{100 * r['share_fb']:>9.1f}%  {r['class']}"
        )
    d = result.first_failing_delay()
    lines.append(
        "first delay that does not converge: "
        + ("none up to the largest tried" if d is None else f"{1000 * d:.0f} ms")
    )
    return "\n".join(lines)


def forcefield_text(result: ForceFieldResult) -> str:
    """The summary as a table [mm]."""
    cols = (
        ("baseline_abs_deviation_m", "baseline |dev|"),
        ("early_field_abs_deviation_m", "early field |dev|"),
        ("late_field_abs_deviation_m", "late field |dev|"),
        ("after_effect_mean_deviation_m", "after-effect dev"),
        ("late_washout_abs_deviation_m", "late washout |dev|"),
    )
    lines = [
        f"Force-field adaptation: curl b = {result.settings['b']:g} N s/m, "
        f"{result.settings['load_kg']:g} kg; change of the reach's path deviation from "
        "baseline [mm]",
        f"{'controller':<10}" + "".join(f"{h:>20}" for _, h in cols) + f"{'status':>12}",
    ]
    for name, row in result.summary().items():
        lines.append(
            f"{name:<10}"
            + "".join(f"{1000 * row[k]:>20.1f}" for k, _ in cols)
            + f"{result.curves[name]['status']:>12}"
        )
    return "\n".join(lines)


def modelfree_text(result: ModelFreeReport) -> str:
    """The table, then the claim."""
    st = result.settings
    lines = [
        "Model-free baselines with a cost (CMA-ES, plant in the loop) beside tacit learning "
        "and the model-based optimum: last-cycle endpoint RMS error [m] and energy [J], "
        f"seed {st['seed']}, cost = mean energy + {st['error_weight']:g} J/m x mean error "
        f"over the last {st['last_cycles']} cycles{' (quick)' if st['quick'] else ''}.",
        f"{'load':>6} {'method':<11} | {'error [m]':>9} {'energy [J]':>10} | "
        f"{'evaluations':>11} {'wall [s]':>8} | status",
    ]
    for r in result.rows:
        evals = "-" if r["evaluations"] is None else str(r["evaluations"])
        if r["method"] == "optimum" and r.get("iterations") is not None:
            evals = f"({r['iterations']} it)"
        lines.append(
            f"{r['load_kg']:>4g}kg {r['method']:<11} | {cell(r['error_rms_m'], '.4f', '-'):>9} "
            f"{cell(r['energy_j'], '.2f', '-'):>10} | {evals:>11} "
            f"{cell(r['wall_time_s'], '.1f', '-'):>8} | "
            f"{r['status']}"
        )
    lines.append(
        "The optimum's evaluations: none on the plant (IPOPT iterations on the model); "
        "its wall time is the solve. Wall times are of this machine."
    )
    lines.append("")
    lines.append("Claim: " + result.claim["statement"])
    return "\n".join(lines)
