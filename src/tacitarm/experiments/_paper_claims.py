"""The claims of the paper's results (Tables 1 and 2, Figures 3 to 9), checked against our runs."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from tacitarm.engines.ode.engine import DEFAULT_CFM, DEFAULT_ERP
from tacitarm.experiments._claim_rules import (
    _ENGINE_TEXT,
    _OPTIMUM_TEXT,
    AFTER_TRANSIENT,
    Claim,
    EnginesLike,
    Table2Like,
    _claim,
    _pct,
    _rel,
)
from tacitarm.metrics.cycles import CycleMetrics
from tacitarm.paper import PAPER_DURATION, START_POSTURE
from tacitarm.paper import published as paper
from tacitarm.result import SimulationResult


def _shares(metrics: dict[tuple[str, float], CycleMetrics]) -> list[Claim]:
    out = []
    for load in (0.0, 0.5):
        m = metrics[("tacit", load)]
        fb, ff = float(m.share_fb[-1]), float(m.share_ff[-1])
        pfb, pff = paper.FINAL_SHARES[load]["fb"], paper.FINAL_SHARES[load]["ff"]
        # points of share; the band is 4 (FB) or 3 (FF) points, marginal within 1 of its edge
        slack_fb = min(4.0 - 100 * abs(fb - pfb), 100 * (m.share_fb[0] - fb))
        out.append(
            _claim(
                f"fb-share-{load:g}kg",
                f"FB share falls to about {100 * pfb:.0f} % ({load:g} kg)",
                f"{100 * pfb:.0f} % (discussion, Table 1)",
                f"{100 * fb:.1f} % at 70 s (from {100 * m.share_fb[0]:.0f} %)",
                slack_fb,
                1.0,
                "within 4 points of the paper's share and below the first cycle's; marginal "
                "within 1 point of the band's edge",
            )
        )
        slack_ff = min(3.0 - 100 * abs(ff - pff), 100 * (ff - m.share_ff[0]))
        out.append(
            _claim(
                f"ff-share-{load:g}kg",
                f"FF share rises to about {100 * pff:.0f} % ({load:g} kg)",
                f"{100 * pff:.0f} % (discussion, Table 1)",
                f"{100 * ff:.1f} % at 70 s (from {100 * m.share_ff[0]:.0f} %)",
                slack_ff,
                1.0,
                "within 3 points of the paper's share and above the first cycle's; marginal "
                "within 1 point of the band's edge",
            )
        )
    return out


def _correlation(metrics) -> Claim:
    pd_r = [abs(float(metrics[("pd", ld)].correlation[-1])) for ld in (0.0, 0.5)]
    tc_r = [abs(float(metrics[("tacit", ld)].correlation[-1])) for ld in (0.0, 0.5)]
    slack = min(min(t - 0.5, t - 2 * p) for t, p in zip(tc_r, pd_r, strict=True))
    return _claim(
        "synergy-correlation",
        "shoulder-elbow correlation is low for PD and high for tacit learning",
        "low for PD, high for tacit (sec. 3.2, Fig. 5)",
        "|r| PD "
        + ", ".join(f"{x:.2f}" for x in pd_r)
        + "; tacit "
        + ", ".join(f"{x:.2f}" for x in tc_r)
        + " (0 / 0.5 kg, last cycle)",
        slack,
        0.1,
        "at each load, tacit's |r| above 0.5 and above twice PD's; marginal when it clears "
        "either by less than 0.1",
    )


def _joint_energy(metrics) -> Claim:
    m = metrics[("tacit", 0.5)]
    e0, e1 = m.energy_joint[m.at(AFTER_TRANSIENT)], m.energy_joint[-1]
    slack = min(_rel(e1[1], e0[1]), -_rel(e1[0], e0[0]))
    return _claim(
        "joint-energy-shift",
        "elbow energy rises while shoulder energy falls during learning (0.5 kg)",
        "elbow up, shoulder down (sec. 3.3, Fig. 7)",
        f"shoulder {e0[0]:.2f} -> {e1[0]:.2f} J ({_pct(_rel(e1[0], e0[0]))}), elbow "
        f"{e0[1]:.2f} -> {e1[1]:.2f} J ({_pct(_rel(e1[1], e0[1]))}) (10 s -> 70 s)",
        slack,
        0.05,
        "from the cycle ending at 10 s (after the start-up transient) to the last, the elbow's "
        "energy rises and the shoulder's falls; marginal when either changes by less than 5 %",
    )


def _convergence(metrics) -> Claim:
    worst, where = 0.0, ""
    for load in (0.0, 0.5):
        m = metrics[("tacit", load)]
        for key, x in (
            ("error_rms", m.error_rms),
            ("energy", m.energy),
            ("energy_ff", m.energy_ff),
            ("energy_fb", m.energy_fb),
        ):
            r = float(m.variability[key][-1] / x[-1])
            if r >= worst:
                worst, where = r, f"{key}, {load:g} kg"
    return _claim(
        "convergence",
        "error, energy and the FF/FB energies converge (variability towards 0)",
        "variability 0.0-0.02 at 70 s (Table 1)",
        f"largest last-cycle variability {100 * worst:.2f} % of its value ({where})",
        100 * (0.01 - worst),
        0.5,
        "tacit at both loads: every last-cycle variability below 1 % of its value; marginal "
        "above 0.5 %",
    )


def _high_gain(metrics) -> list[Claim]:
    err_parts, e_parts, err_slack, e_slack = [], [], math.inf, math.inf
    for load in (0.0, 0.5):
        hg, tc = metrics[("high_gain_pd", load)], metrics[("tacit", load)]
        ratio = float(hg.error_rms[-1] / tc.error_rms[-1])
        err_slack = min(err_slack, 2.0 - ratio)
        err_parts.append(
            f"{load:g} kg: HG {hg.error_rms[-1]:.3f} m, tacit "
            f"{tc.error_rms[-1]:.3f} m (x{ratio:.2f})"
        )
        d = _rel(hg.energy[-1], tc.energy[-1])
        e_slack = min(e_slack, d)
        e_parts.append(
            f"{load:g} kg: HG {hg.energy[-1]:.2f} J, tacit {tc.energy[-1]:.2f} J (HG {_pct(d)})"
        )
    p = paper.TABLE1
    perr = "; ".join(
        f"{ld:g} kg: HG {p[ld][PAPER_DURATION]['high_gain_pd'][0]:.3f} m, tacit "
        f"{p[ld][PAPER_DURATION]['tacit'][0][0]:.3f} m"
        for ld in (0.0, 0.5)
    )
    pen = "; ".join(
        f"{ld:g} kg: HG {p[ld][PAPER_DURATION]['high_gain_pd'][1]:.2f} J, tacit "
        f"{p[ld][PAPER_DURATION]['tacit'][1][0]:.2f} J"
        for ld in (0.0, 0.5)
    )
    return [
        _claim(
            "high-gain-similar-error",
            "high-gain PD (4 k) reaches an error of similar scale to tacit learning's",
            f"{perr} (sec. 3.3, Table 1)",
            "; ".join(err_parts),
            err_slack,
            0.4,
            "at both loads, HG's last-cycle error below twice tacit's; marginal above 1.6 times",
        ),
        _claim(
            "high-gain-more-energy",
            "high-gain PD needs more energy than tacit learning",
            f"{pen} (sec. 3.3, Table 1)",
            "; ".join(e_parts),
            e_slack,
            0.05,
            "at both loads, HG's last-cycle energy above tacit's; marginal when by less than 5 %",
        ),
    ]


def _directions(directions: Sequence[tuple[SimulationResult, CycleMetrics]]) -> list[Claim]:
    ms = [m for _, m in directions]
    energies = np.array([m.energy[-1] for m in ms])
    if len(ms) >= 2:
        others = np.delete(energies, 1)
        slack_e = _rel(energies[1], others.max())
    else:
        slack_e = -math.inf
    out = [
        _claim(
            "direction2-most-energy",
            "direction 2 needs the most energy (multidirectional reaching)",
            "direction 2 highest (sec. 3.3, Fig. 9)",
            ", ".join(
                f"direction {i + 1}: {m.energy[-1]:.2f} J, {m.error_rms[-1]:.3f} m"
                for i, m in enumerate(ms)
            ),
            slack_e,
            0.10,
            "tacit learning's last-cycle energy is largest for direction 2; marginal when less "
            "than 10 % above the next",
        )
    ]
    if len(ms) >= 2:
        m = ms[1]
        i_min = int(np.argmin(m.error_rms))
        var_e = float(m.variability["energy"][-1] / m.energy[-1])
        var_err = float(m.variability["error_rms"][-1] / m.error_rms[-1])
        growth = _rel(m.error_rms[-1], m.error_rms[i_min])
        # fractions: variability below 1 % and the last error within 10 % of the lowest
        slack = min(0.01 - var_e, 0.01 - var_err, 0.10 - growth)
        ours = (
            f"error {m.error_rms[i_min]:.3f} m at {m.t_end[i_min]:g} s (lowest) -> "
            f"{m.error_rms[-1]:.3f} m at {m.t_end[-1]:g} s; last-cycle variability "
            f"{100 * var_err:.1f} % (error), {100 * var_e:.1f} % (energy) of its value"
        )
    else:
        slack, ours = -math.inf, "no direction 2 run"
    out.append(
        _claim(
            "direction2-converges",
            "direction 2 converges too, with more energy than the others",
            "each direction learned, direction 2 with larger energy (sec. 3.3, Fig. 9)",
            ours,
            slack,
            0.005,
            "direction 2's last-cycle error and energy vary by less than 1 % of their value "
            "and its last error is within 10 % of its lowest; marginal within 0.5 points of a "
            "limit",
        )
    )
    return out


def _energy_vs_pd(metrics) -> list[Claim]:
    p = paper.TABLE1
    tc, pd = metrics[("tacit", 0.5)], metrics[("pd", 0.5)]
    d = _rel(tc.energy[-1], pd.energy[-1])
    pt, pp = p[0.5][PAPER_DURATION]["tacit"][1][0], p[0.5][PAPER_DURATION]["pd"][1]
    out = [
        _claim(
            "tacit-less-energy-than-pd-0.5kg",
            "with 0.5 kg, tacit learning uses less energy than PD",
            f"tacit {pt:.2f} J, PD {pp:.2f} J ({_pct(_rel(pt, pp))}) at 70 s (sec. 3.3, Table 1)",
            f"tacit {tc.energy[-1]:.2f} J, PD {pd.energy[-1]:.2f} J ({_pct(d)}) at 70 s",
            -d,
            0.05,
            "tacit's last-cycle energy below PD's at 0.5 kg; marginal when by less than 5 %",
        )
    ]
    parts, papers, slack = [], [], math.inf
    for load in (0.0, 0.5):
        t, q = metrics[("tacit", load)], metrics[("pd", load)]
        d = _rel(t.energy[-1], q.energy[-1])
        slack = min(slack, 0.15 - abs(d))
        parts.append(
            f"{load:g} kg: tacit {t.energy[-1]:.2f} J, PD {q.energy[-1]:.2f} J ({_pct(d)})"
        )
        pt, pp = p[load][PAPER_DURATION]["tacit"][1][0], p[load][PAPER_DURATION]["pd"][1]
        papers.append(f"{load:g} kg: {pt:.2f} J vs {pp:.2f} J ({_pct(_rel(pt, pp))})")
    out.append(
        _claim(
            "energy-similar-fb-tacit",
            "the absolute energy is not significantly different between PD feedback and tacit "
            "learning",
            "; ".join(papers) + " (sec. 3.3, Table 1)",
            "; ".join(parts),
            slack,
            0.05,
            "at both loads, tacit's last-cycle energy within 15 % of PD's (the paper's largest "
            "gap is 12 %); marginal beyond 10 %",
        )
    )
    return out


def _errors(metrics) -> list[Claim]:
    parts, slack = [], math.inf
    for load in (0.0, 0.5):
        t, q = metrics[("tacit", load)].error_rms[-1], metrics[("pd", load)].error_rms[-1]
        slack = min(slack, 1.0 - t / q)
        parts.append(f"{load:g} kg: tacit {t:.3f} m, PD {q:.3f} m")
    p = paper.TABLE1
    out = [
        _claim(
            "tacit-error-below-pd",
            "tacit learning tracks the target more accurately than PD at every load",
            "; ".join(
                f"{ld:g} kg: tacit {p[ld][PAPER_DURATION]['tacit'][0][0]:.3f} m, PD "
                f"{p[ld][PAPER_DURATION]['pd'][0]:.3f} m"
                for ld in (0.0, 0.5)
            )
            + " (Table 1)",
            "; ".join(parts),
            slack,
            0.2,
            "at both loads, tacit's last-cycle error below PD's; marginal when by less than 20 %",
        )
    ]
    parts, slack = [], math.inf
    for load in (0.0, 0.5):
        tm, pm = metrics[("tacit", load)], metrics[("pd", load)]
        te = np.array([tm.error_rms[tm.at(x)] for x in paper.TABLE1_TIMES])
        falls = float(np.min(-np.diff(te) / te[:-1]))  # smallest fall between Table 1 times
        third = float(1.0 / 3.0 - tm.error_rms[-1] / tm.error_rms[0])
        after = pm.error_rms[pm.at(AFTER_TRANSIENT) :]
        spread = float(np.ptp(after) / after.mean())
        # fractions; the smallest of: the falls, the third, and PD's 2 % band
        slack = min(slack, falls, third, 0.02 - spread)
        parts.append(
            f"{load:g} kg: tacit {tm.error_rms[0]:.3f} -> {tm.error_rms[-1]:.3f} m (smallest "
            f"fall between Table 1 times {100 * falls:.1f} %), PD spread after 10 s "
            f"{100 * spread:.2f} %"
        )
    out.append(
        _claim(
            "tacit-error-falls-pd-flat",
            "tacit learning's error is minimised during learning; PD's stays constant",
            "tacit falls at every time of Table 1, PD constant (sec. 3.3, Table 1)",
            "; ".join(parts),
            slack,
            0.01,
            "at both loads, tacit's error falls between each pair of Table 1 times and ends "
            "below a third of the first cycle's, and PD's error from 10 s on spreads by less "
            "than 2 % of its mean; marginal when any of these holds by less than 1 point",
        )
    )
    return out


def _energy_trends(metrics) -> list[Claim]:
    p = paper.TABLE1
    parts, slack = [], math.inf
    for load in (0.0, 0.5):
        m = metrics[("pd", load)]
        after = m.energy[m.at(20.0) :]
        spread = float(np.ptp(after) / after.mean())
        slack = min(slack, 0.05 - spread)
        parts.append(
            f"{load:g} kg: {after.min():.2f}-{after.max():.2f} J (spread {100 * spread:.1f} %)"
        )
    papers = "; ".join(
        f"{ld:g} kg: {min(p[ld][t]['pd'][1] for t in (20.0, 40.0, 70.0)):.2f}-"
        f"{max(p[ld][t]['pd'][1] for t in (20.0, 40.0, 70.0)):.2f} J"
        for ld in (0.0, 0.5)
    )
    out = [
        _claim(
            "pd-energy-constant",
            "PD's energy stays constant after the start-up transient (no adaptation)",
            f"{papers} from 20 s (sec. 3.3, Table 1)",
            "; ".join(parts),
            slack,
            0.02,
            "at both loads, PD's energy per cycle from 20 s on spreads by less than 5 % of its "
            "mean; marginal above 3 %",
        )
    ]
    parts, papers, slack = [], [], math.inf
    for load in (0.0, 0.5):
        m = metrics[("tacit", load)]
        e0, e1 = float(m.energy[m.at(AFTER_TRANSIENT)]), float(m.energy[-1])
        d = _rel(e1, e0)
        slack = min(slack, 0.02 - d)
        parts.append(f"{load:g} kg: {e0:.2f} -> {e1:.2f} J ({_pct(d)})")
        q0, q1 = p[load][AFTER_TRANSIENT]["tacit"][1][0], p[load][PAPER_DURATION]["tacit"][1][0]
        papers.append(f"{load:g} kg: {q0:.2f} -> {q1:.2f} J ({_pct(_rel(q1, q0))})")
    out.append(
        _claim(
            "tacit-energy-minimized",
            "tacit learning's energy is minimised during learning",
            "; ".join(papers) + " (10 s -> 70 s, sec. 3.3, Table 1)",
            "; ".join(parts) + " (10 s -> 70 s)",
            slack,
            0.04,
            "at both loads, tacit's last-cycle energy is at most 2 % above that of the cycle "
            "ending at 10 s (after the start-up transient); marginal unless it has fallen by at "
            "least 2 %",
        )
    )
    return out


def _optimum(metrics, table2: Table2Like) -> Claim:
    parts, papers, slack = [], [], math.inf
    for row in table2.rows:
        load = float(row["load_kg"])
        tacit = (
            float(metrics[("tacit", load)].energy[-1])
            if ("tacit", load) in metrics
            else (float(row["tacit_energy_j"]))
        )
        opt = float(row["energy_j"])
        d = _rel(tacit, opt)
        slack = min(slack, 0.10 - abs(d))
        parts.append(f"{load:g} kg: tacit {tacit:.2f} J, optimum {opt:.2f} J ({_pct(d)})")
        pt, po = paper.TABLE1[load][PAPER_DURATION]["tacit"][1][0], paper.TABLE2[load][1]
        papers.append(f"{load:g} kg: tacit {pt:.2f} J, optimum {po:.2f} J ({_pct(_rel(pt, po))})")
    return _claim(
        "optimum-energy",
        _OPTIMUM_TEXT,
        "; ".join(papers) + " (sec. 3.4, Table 2)",
        "; ".join(parts),
        slack,
        0.02,
        "at both loads, tacit's last-cycle energy within 10 % of the model-based optimum's "
        "(replayed, feedback included, as in Table 2); marginal beyond 8 %",
    )


#: The paper's engine with the paper's parameters: ODE's world stepper (dWorldStep) at
#: ODE's own ERP and CFM, the segments' inertias as given, the paper's 1 ms step.
PAPER_ENGINE = {
    "engine": "ode",
    "stepper": "world",
    "erp": DEFAULT_ERP,
    "cfm": DEFAULT_CFM,
    "inertia": "given",
    "dt_s": 1e-3,
}


def paper_engine_rows(engines: EnginesLike) -> list[dict]:
    """The rows of the engines experiment at :data:`PAPER_ENGINE` (empty if it did not run)."""
    return [r for r in engines.rows if all(r.get(k) == x for k, x in PAPER_ENGINE.items())]


def _paper_engine(engines: EnginesLike) -> Claim | None:
    """The claim ``"paper-engine-energies"``, or ``None`` where ODE was not run (skipped)."""
    rows = paper_engine_rows(engines)
    if not rows or any(r["status"] == "skipped" for r in rows):
        return None
    parts, papers, slack = [], [], math.inf
    for r in rows:
        cell = f"{r['controller']} {float(r['load_kg']):g} kg"
        papers.append(f"{cell} {float(r['paper_energy_j']):.2f} J")
        if r["status"] != "ok":
            slack = -math.inf
            parts.append(f"{cell} {r['status']} ({r['reason']})")
            continue
        d = _rel(float(r["energy_j"]), float(r["paper_energy_j"]))
        slack = min(slack, 0.10 - abs(d))
        parts.append(f"{cell} {float(r['energy_j']):.2f} J ({_pct(d)})")
    return _claim(
        "paper-engine-energies",
        _ENGINE_TEXT,
        "; ".join(papers) + " (Table 1, 70 s; simulated with ODE through MatODE, sec. 1, 2.4)",
        "ODE dWorldStep, ERP 0.2, CFM 1e-10 (ODE's defaults), given inertias, dt 1 ms, last "
        "cycle: " + "; ".join(parts),
        slack,
        0.02,
        "each of Table 1's six last-cycle energies (PD, tacit learning and high-gain PD at 0 "
        "and 0.5 kg) on ODE at the paper's settings within 10 % of the paper's; marginal "
        "beyond 8 % (the band of the other energy claims)",
    )


def _shift_everywhere(metrics, directions) -> Claim:
    runs = [(f"{ld:g} kg", metrics[("tacit", ld)]) for ld in (0.0, 0.5)]
    runs += [(f"direction {i + 1}", m) for i, (_, m) in enumerate(directions)]
    parts, slack = [], math.inf
    for name, m in runs:
        ff, fb = float(m.share_ff[-1]), float(m.share_fb[-1])
        s = min(ff - m.share_ff[0], ff - fb, 0.5 * m.share_fb[0] - fb)
        slack = min(slack, float(s))
        parts.append(
            f"{name}: FF {100 * ff:.0f} %, FB {100 * fb:.0f} % (from {100 * m.share_fb[0]:.0f} %)"
        )
    return _claim(
        "ff-fb-shift-everywhere",
        "the FF share grows and the FB share shrinks for all directions and loads",
        "for all the directions and different loads (discussion)",
        "; ".join(parts),
        slack,
        0.05,
        "in every tacit run (both loads, three directions), at 70 s the FF share is above its "
        "first cycle's and above the FB share, and the FB share is below half its first "
        "cycle's; marginal when one holds by less than 5 points",
    )


def _last_cycle(res: SimulationResult) -> slice:
    per = round(res.task.period / res.dt)
    k = res.t.shape[0] // per
    return slice((k - 1) * per, k * per)


def _phase_form(results) -> Claim:
    dist, centred = {}, {}
    for ctrl in ("pd", "tacit"):
        a, b = (
            np.degrees(results[(ctrl, ld)].q[_last_cycle(results[(ctrl, ld)]), :2])
            for ld in (0.0, 0.5)
        )
        n = min(len(a), len(b))
        a, b = a[:n], b[:n]
        dist[ctrl] = float(np.sqrt(((a - b) ** 2).sum(axis=1).mean()))
        c = (a - a.mean(axis=0)) - (b - b.mean(axis=0))
        centred[ctrl] = float(np.sqrt((c**2).sum(axis=1).mean()))
    return _claim(
        "phase-form-similar-across-loads",
        "the shoulder-elbow phase form is similar across loads for tacit learning, not for PD",
        "PD's phase form changes with 0.5 kg, tacit's is similar (sec. 3.2, Fig. 5)",
        f"RMS distance between the 0 and 0.5 kg last-cycle paths: tacit {dist['tacit']:.1f} "
        f"deg, PD {dist['pd']:.1f} deg (shape alone, means removed: tacit "
        f"{centred['tacit']:.1f}, PD {centred['pd']:.1f} deg)",
        1.0 - dist["tacit"] / dist["pd"],
        0.2,
        "the RMS distance, paired in time, between the last cycle's (shoulder, elbow) paths at "
        "0 and 0.5 kg is smaller for tacit than for PD; marginal when by less than 20 %",
    )


def _neutral(results) -> Claim:
    parts, slack = [], math.inf
    for load in (0.0, 0.5):
        d = {}
        for ctrl in ("pd", "tacit"):
            res = results[(ctrl, load)]
            gains = res.controller.get("gains", {}) if isinstance(res.controller, dict) else {}
            neutral = np.asarray(gains.get("neutral", START_POSTURE), dtype=float)
            q = res.q[_last_cycle(res)]
            d[ctrl] = float(np.degrees(np.sqrt(((q - neutral) ** 2).sum(axis=1)).mean()))
        slack = min(slack, 0.5 - d["tacit"] / d["pd"])
        parts.append(f"{load:g} kg: tacit {d['tacit']:.1f} deg, PD {d['pd']:.1f} deg")
    return _claim(
        "toward-neutral-posture",
        "tacit learning seeks the joint space around the neutral posture (0, 90, 0) deg",
        "tacit's phase portraits shift toward the neutral posture (sec. 3.1, Fig. 4)",
        "mean distance of the last cycle's joint angles from neutral: " + "; ".join(parts),
        slack,
        0.1,
        "at both loads, tacit's last-cycle mean distance from the neutral posture is below "
        "half PD's; marginal above 40 %",
    )


def _ff_pattern(results) -> Claim:
    parts, worst = [], 0.0
    for load in (0.0, 0.5):
        res = results[("tacit", load)]
        last = _last_cycle(res)
        per = last.stop - last.start
        a = res.tau_ff[last]
        b = res.tau_ff[last.start - per : last.start]
        r = float(np.sqrt(((a - b) ** 2).mean()) / np.sqrt((a**2).mean()))
        worst = max(worst, r)
        parts.append(f"{load:g} kg: {100 * r:.2f} %")
    return _claim(
        "ff-pattern-converges",
        "the integrated (FF) torque converges to a fixed within-cycle pattern",
        "converging into a certain form (sec. 3.2, Fig. 6)",
        "RMS change of the FF torque from the second-last to the last cycle, over its RMS: "
        + "; ".join(parts),
        100 * (0.01 - worst),
        0.5,
        "at both loads, the FF torques of the last two cycles differ by less than 1 % RMS of "
        "their value; marginal above 0.5 %",
    )
