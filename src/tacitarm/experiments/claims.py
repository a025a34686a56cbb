"""The paper's qualitative claims, each checked against our results with its number."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tacitarm.experiments import paper
from tacitarm.metrics.cycles import CycleMetrics

__all__ = ["Claim", "check_claims"]


@dataclass(frozen=True)
class Claim:
    """One claim: what the paper says, what we measured, and the verdict."""

    text: str
    paper: str
    ours: str
    reproduced: bool
    rule: str


def check_claims(
    metrics: dict[tuple[str, float], CycleMetrics], directions: list[CycleMetrics]
) -> list[Claim]:
    """Check the claims on the Table 1 metrics and the multidirectional runs.

    Parameters
    ----------
    metrics : dict
        ``(controller, load_kg) -> CycleMetrics`` for ``"pd"``, ``"tacit"`` and
        ``"high_gain_pd"`` at 0 and 0.5 kg (70 s runs).
    directions : list of CycleMetrics
        Tacit learning on the three tilted lines, in order.
    """
    out = []
    for load in (0.0, 0.5):
        m = metrics[("tacit", load)]
        fb, ff = m.share_fb[-1], m.share_ff[-1]
        pfb, pff = paper.FINAL_SHARES[load]["fb"], paper.FINAL_SHARES[load]["ff"]
        out.append(Claim(
            f"FB share falls to about {100 * pfb:.0f} % ({load:g} kg)",
            f"{100 * pfb:.0f} %", f"{100 * fb:.1f} % at 70 s (from {100 * m.share_fb[0]:.0f} %)",
            bool(abs(fb - pfb) <= 0.04 and fb < m.share_fb[0]),
            "within 4 points of the paper and below the first cycle's",
        ))  # fmt: skip
        out.append(Claim(
            f"FF share rises to about {100 * pff:.0f} % ({load:g} kg)",
            f"{100 * pff:.0f} %", f"{100 * ff:.1f} % at 70 s (from {100 * m.share_ff[0]:.0f} %)",
            bool(abs(ff - pff) <= 0.03 and ff > m.share_ff[0]),
            "within 3 points of the paper and above the first cycle's",
        ))  # fmt: skip
    pd_r = [abs(metrics[("pd", ld)].correlation[-1]) for ld in (0.0, 0.5)]
    tc_r = [abs(metrics[("tacit", ld)].correlation[-1]) for ld in (0.0, 0.5)]
    out.append(Claim(
        "shoulder-elbow correlation is low for PD and high for tacit learning",
        "low / high (Fig. 5)",
        "|r| PD " + ", ".join(f"{x:.2f}" for x in pd_r) + "; tacit "
        + ", ".join(f"{x:.2f}" for x in tc_r) + " (0 / 0.5 kg, last cycle)",
        bool(all(t > 0.5 and t > 2 * p for t, p in zip(tc_r, pd_r, strict=True))),
        "at each load, tacit |r| above 0.5 and above twice PD's",
    ))  # fmt: skip
    m = metrics[("tacit", 0.5)]
    # the paper: the first cycles are the start-up transient of the PD part
    e0, e1 = m.energy_joint[m.at(10.0)], m.energy_joint[-1]
    out.append(Claim(
        "elbow energy rises while shoulder energy falls during learning (0.5 kg)",
        "elbow up, shoulder down (Fig. 7)",
        f"shoulder {e0[0]:.2f} -> {e1[0]:.2f} J, elbow {e0[1]:.2f} -> {e1[1]:.2f} J "
        "(10 s -> 70 s)",
        bool(e1[1] > e0[1] and e1[0] < e0[0]),
        "the cycle ending at 10 s (after the start-up transient) against the last",
    ))  # fmt: skip
    worst = 0.0
    for load in (0.0, 0.5):
        m = metrics[("tacit", load)]
        for key, x in (("error_rms", m.error_rms), ("energy", m.energy),
                       ("energy_ff", m.energy_ff), ("energy_fb", m.energy_fb)):  # fmt: skip
            worst = max(worst, float(m.variability[key][-1] / x[-1]))
    out.append(Claim(
        "error, energy and the FF/FB energies converge (variability towards 0)",
        "variability 0.0-0.02 at 70 s (Table 1)",
        f"largest last-cycle variability {100 * worst:.2f} % of its value",
        bool(worst < 0.01),
        "every last-cycle variability below 1 % of its value",
    ))  # fmt: skip
    parts, ok = [], True
    for load in (0.0, 0.5):
        hg, tc = metrics[("high_gain_pd", load)], metrics[("tacit", load)]
        parts.append(f"{load:g} kg: HG {hg.error_rms[-1]:.3f} m / {hg.energy[-1]:.1f} J, "
                     f"tacit {tc.error_rms[-1]:.3f} m / {tc.energy[-1]:.1f} J")  # fmt: skip
        ok &= bool(hg.error_rms[-1] < 2 * tc.error_rms[-1] and hg.energy[-1] > tc.energy[-1])
    out.append(Claim(
        "high-gain PD reaches a similar error at a higher energy",
        "0.030 m / 17.92 J vs 0.022 m / 15.05 J; 0.047 m / 31.20 J vs 0.045 m / 23.20 J",
        "; ".join(parts), ok,
        "HG error below twice tacit's and HG energy above tacit's, at both loads",
    ))  # fmt: skip
    energies = np.array([d.energy[-1] for d in directions])
    out.append(Claim(
        "direction 2 needs the most energy (multidirectional reaching)",
        "direction 2 highest (Fig. 9)",
        ", ".join(f"direction {i + 1}: {e:.2f} J, {d.error_rms[-1]:.3f} m"
                  for i, (e, d) in enumerate(zip(energies, directions, strict=True))),
        bool(len(energies) >= 2 and int(np.argmax(energies)) == 1),
        "last-cycle energy of tacit learning, largest for direction 2",
    ))  # fmt: skip
    return out
