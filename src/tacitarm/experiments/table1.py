"""Reproduce Table 1 of the paper: per-cycle error and energy of PD, tacit and high-gain PD."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from tacitarm._report import Report
from tacitarm._validation import ParameterError
from tacitarm.metrics.cycles import CycleMetrics, cycle_metrics
from tacitarm.paper import (
    CONTROLLER_NAMES,
    PAPER_LOADS,
    scenario,
)
from tacitarm.paper import published as paper

__all__ = ["Table1", "table1", "tabulate"]


@dataclass(frozen=True)
class Table1(Report):
    """Our Table 1 beside the paper's.

    Attributes
    ----------
    rows : list of dict
        One row per (load, time, controller); see :meth:`records`.
    metrics : dict
        ``(controller, load_kg) -> CycleMetrics`` of the full runs.
    settings : dict
        How the runs were made.
    """

    rows: list[dict[str, Any]]
    metrics: dict[tuple[str, float], CycleMetrics]
    settings: dict[str, Any]

    def records(self) -> list[dict[str, Any]]:
        """Rows as plain dicts (the ``--format json`` output)."""
        return [dict(r) for r in self.rows]


def _f(x) -> float | None:
    return None if x is None else float(x)


def table1(
    *,
    engine: str = "native",
    integrator: str = "semi_implicit_euler",
    dt: float = 1e-3,
    com: str = "de_leva",
    energy: str = "abs_work",
    progress: Callable[[str], None] | None = None,
) -> Table1:
    """Run the six runs of Table 1 (3 controllers x 2 loads, 70 s each) and tabulate them.

    Parameters
    ----------
    engine, integrator, dt
        Simulation settings (see :func:`tacitarm.simulate`); dt in [s].
    com : {"de_leva", "mid"}
        Centres of mass of the arm.
    energy : str
        Energy reading (see :mod:`tacitarm.metrics.cycles`).
    progress : callable, optional
        Called with a short message before each run.
    """
    metrics: dict[tuple[str, float], CycleMetrics] = {}
    for load in PAPER_LOADS:
        for ctrl in CONTROLLER_NAMES:
            sc = scenario(f"{ctrl}-{load:g}kg", com=com)
            if progress:
                progress(f"Table 1: {sc.name} on {engine}")
            res = sc.run(engine=engine, integrator=integrator, dt=dt)
            metrics[(ctrl, load)] = cycle_metrics(res, energy=energy)
    settings = {"engine": engine, "integrator": integrator, "dt": dt, "com": com, "energy": energy}
    return tabulate(metrics, settings)


def tabulate(metrics: dict[tuple[str, float], CycleMetrics], settings: dict[str, Any]) -> Table1:
    """Table 1 from runs already made (for example by :func:`~.paper_runs.run_paper`).

    Parameters
    ----------
    metrics : dict
        ``(controller, load_kg) -> CycleMetrics`` for every controller of
        :data:`~tacitarm.paper.setup.CONTROLLER_NAMES` at 0 and 0.5 kg,
        70 s runs.
    settings : dict
        How they were made: ``engine``, ``integrator``, ``dt`` [s], ``com`` and ``energy``.
    """
    missing = [(c, ld) for ld in PAPER_LOADS for c in CONTROLLER_NAMES if (c, ld) not in metrics]
    if missing:
        raise ParameterError(f"metrics must hold every (controller, load) run, missing {missing}")
    rows = []
    for load in PAPER_LOADS:
        for t in paper.TABLE1_TIMES:
            for ctrl in CONTROLLER_NAMES:
                m = metrics[(ctrl, load)]
                i = m.at(t)
                ref = paper.TABLE1[load][t][ctrl]
                tacit = ctrl == "tacit"
                if tacit:
                    (pe, pev), (pE, pEv), (pff, pffv), (pfb, pfbv) = ref
                else:
                    (pe, pE), pev = ref, None
                    pEv = pff = pffv = pfb = pfbv = None
                var = m.variability
                rows.append(
                    {
                        "load_kg": load,
                        "time_s": t,
                        "controller": ctrl,
                        "error_rms_m": float(m.error_rms[i]),
                        "energy_j": float(m.energy[i]),
                        "energy_ff_j": float(m.energy_ff[i]) if tacit else None,
                        "energy_fb_j": float(m.energy_fb[i]) if tacit else None,
                        "share_ff": float(m.share_ff[i]) if tacit else None,
                        "share_fb": float(m.share_fb[i]) if tacit else None,
                        "error_var_m": float(var["error_rms"][i]) if tacit else None,
                        "energy_var_j": float(var["energy"][i]) if tacit else None,
                        "energy_ff_var_j": float(var["energy_ff"][i]) if tacit else None,
                        "energy_fb_var_j": float(var["energy_fb"][i]) if tacit else None,
                        "correlation": float(m.correlation[i]),
                        "paper_error_rms_m": pe,
                        "paper_energy_j": pE,
                        "paper_energy_ff_j": _f(pff),
                        "paper_energy_fb_j": _f(pfb),
                        "paper_error_var_m": _f(pev),
                        "paper_energy_var_j": _f(pEv),
                        "paper_energy_ff_var_j": _f(pffv),
                        "paper_energy_fb_var_j": _f(pfbv),
                    }
                )
    return Table1(rows, dict(metrics), dict(settings))
