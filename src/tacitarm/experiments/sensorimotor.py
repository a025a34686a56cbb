"""Tacit learning under sensory delay and signal-dependent motor noise.

Runs the paper's 70 s tacit task (0.5 kg by default) at the paper's gains
with a feedback delay from 0 to 100 ms on everything the controller senses,
and with motor noise whose standard deviation is proportional to the
command (Harris and Wolpert 1998), several seeds per level; classifies every
run (:func:`tacitarm.sweeps.classify.classify_run`) and reports its last
cycle's error and energy, and the first delay at which the run stops
converging.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from tacitarm import _validation as v
from tacitarm._report import Report
from tacitarm.paper import PAPER_DURATION
from tacitarm.simulation.batch import simulate_batch
from tacitarm.spec import RunSpec
from tacitarm.sweeps.classify import classify_run, run_class_inputs

__all__ = ["DEFAULT_DELAYS", "DEFAULT_NOISES", "SensorimotorResult", "sensorimotor"]

#: Feedback delays [s].
DEFAULT_DELAYS = tuple(round(0.01 * i, 3) for i in range(11))
#: Motor noise levels: standard deviation relative to the command [-].
DEFAULT_NOISES = (0.0, 0.05, 0.1, 0.2, 0.4)


@dataclass(frozen=True)
class SensorimotorResult(Report):
    """One row per run: ``kind`` (delay or noise), ``level``, ``seed``, class and metrics."""

    rows: list[dict[str, Any]]
    settings: dict[str, Any]

    def first_failing_delay(self) -> float | None:
        """The smallest delay [s] whose run does not converge, or ``None``."""
        bad = [r["level"] for r in self.rows if r["kind"] == "delay" and r["class"] != "converged"]
        return min(bad) if bad else None

    def document(self) -> dict[str, Any]:
        """Rows, settings and the first failing delay (what :meth:`to_json` writes)."""
        return {
            "settings": self.settings,
            "rows": self.rows,
            "first_failing_delay_s": self.first_failing_delay(),
        }


def sensorimotor(
    delays: Sequence[float] = DEFAULT_DELAYS,
    noises: Sequence[float] = DEFAULT_NOISES,
    *,
    seeds: int = 3,
    load_kg: float = 0.5,
    duration: float = PAPER_DURATION,
    threads: int | None = None,
    progress: Callable[[str], None] | None = None,
) -> SensorimotorResult:
    """Run the delay and noise scales (all runs in one batch, ``record="cycles"``).

    Parameters
    ----------
    delays : sequence of float
        Feedback delays [s], each a whole number of 1 ms steps in [0, 1].
    noises : sequence of float
        Relative motor noise levels [-], >= 0.
    seeds : int
        Seeds per noise level, >= 1.
    load_kg, duration : float
        Hand load [kg] and run length [s].
    threads : int, optional
        numba threads.
    progress : callable, optional
        Called with a message before the batch.
    """

    seeds = v.integer("seeds", seeds, minimum=1)
    # every run is a run description: the paper's arm at the load, tacit learning, the line
    base = RunSpec(
        load_kg=v.real("load_kg [kg]", load_kg, nonnegative=True),
        controller="tacit",
        duration_s=duration,
        record="cycles",
    )
    specs, described = [], []
    for d in delays:
        specs.append(("delay", float(d), 0))
        described.append(base.replace(delay_s=d))
    for s in noises:
        for seed in range(seeds):
            specs.append(("noise", float(s), seed))
            described.append(base.replace(motor_noise=s, seed=seed))
    runs = [spec.to_run() for spec in described]
    if progress:
        progress(f"sensorimotor: {len(runs)} runs")
    out = simulate_batch(runs, record="cycles", threads=threads)
    df = out.cycles()
    rows = []
    for i, (kind, level, seed) in enumerate(specs):
        cyc = df[df.run == i]
        cls, reason = classify_run(cyc, out.status[i], **run_class_inputs(runs[i]))
        last = cyc.iloc[-1] if len(cyc) else None
        rows.append(
            {
                "kind": kind,
                "level": level,
                "seed": seed,
                "class": cls,
                "reason": reason,
                "status": out.status[i]["status"],
                "error_rms_m": float(last.error_rms_m) if last is not None else float("nan"),
                "energy_j": float(last.energy_j) if last is not None else float("nan"),
                "share_fb": float(last.share_fb) if last is not None else float("nan"),
            }
        )
    settings = {
        "load_kg": load_kg,
        "duration_s": duration,
        "seeds": seeds,
        "delays_s": list(map(float, delays)),
        "noises": list(map(float, noises)),
    }

    return SensorimotorResult(rows, settings)
