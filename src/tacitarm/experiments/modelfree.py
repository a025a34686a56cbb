"""Model-free baselines with a cost, beside tacit learning and the model-based optimum.

For the paper's two loads (0 and 0.5 kg), four ways of doing the paper's
reaching task, side by side:

``tacit``
    The paper's run: tacit learning (eq. 2) with the paper's gains, 70 s
    (one plant evaluation, no cost).
``cma_gains``
    CMA-ES on tacit learning's gains ``k, A, B, C``, the plant in the loop
    (:func:`tacitarm.optimal.modelfree.optimise_gains`, 70 s runs).
``cma_torque``
    CMA-ES on a periodic torque profile of the optimum's parametrisation
    (50 intervals of the 2 s cycle), with eq. 1 about the neutral posture as
    feedback (:func:`tacitarm.optimal.modelfree.optimise_torque_profile`).
``optimum``
    tacitarm's Table 2: the model-based minimum-energy optimum (CasADi and
    IPOPT with the plant's equations), replayed on the plant with the
    paper's gains about its orbit (:func:`tacitarm.experiments.table2.table2`).

Energies [J] and errors [m] are each run's last cycle (``energy_j`` with
feedback included for every row). Both CMA-ES searches minimise
``J = mean E + w mean e`` over the last cycles (``w`` = ``error_weight``,
default 1000 J/m; :mod:`tacitarm.optimal.modelfree`).

The report's claim: a model-free optimiser with a cost *reaches* the
optimum's energy at a load when its energy is at most
``(1 + ENERGY_BAND)`` times the optimum's replay energy and its error is at
most tacit learning's (it tracks no worse than the paper's method); it
also says how far tacit learning's energy is from both.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from tacitarm._report import Report
from tacitarm._validation import ParameterError, integer
from tacitarm.experiments.table2 import table2
from tacitarm.optimal.casadi_dynamics import casadi_missing
from tacitarm.optimal.modelfree import (
    ModelFreeResult,
    ModelFreeSettings,
    cma_missing,
    optimise_gains,
    optimise_torque_profile,
)
from tacitarm.optimal.periodic import OptimalControlSettings
from tacitarm.paper import PAPER_DURATION, PAPER_LOADS
from tacitarm.simulation.batch import simulate_batch
from tacitarm.spec.runspec import RunSpec

__all__ = [
    "ENERGY_BAND",
    "FULL",
    "METHODS",
    "QUICK",
    "ModelFreeReport",
    "modelfree",
]

#: Relative band on the optimum's energy within which a model-free optimiser "reaches" it.
ENERGY_BAND = 0.10
METHODS = ("tacit", "cma_gains", "cma_torque", "optimum")

#: The full comparison: evaluations per search, run lengths, intervals.
FULL = {
    "gains_budget": 200,
    "torque_budget": 2000,
    "duration_s": PAPER_DURATION,
    "n_intervals": 50,
    "cycles": 10,
    "last_cycles": 5,
}
#: ``quick=True``: a few generations on short runs and 10 intervals (for tests).
QUICK = {
    "gains_budget": 16,
    "torque_budget": 28,
    "duration_s": 10.0,
    "n_intervals": 10,
    "cycles": 4,
    "last_cycles": 2,
}


@dataclass(frozen=True)
class ModelFreeReport(Report):
    """The four methods at both loads, and the claim.

    Attributes
    ----------
    rows : list of dict
        One per (load, method): ``load_kg``, ``method``, ``energy_j``,
        ``error_rms_m``, ``evaluations`` (plant runs of the search; the
        optimum's ``None``: it evaluates a model), ``iterations`` (IPOPT's,
        the optimum only), ``wall_time_s``, ``cost_j``, ``status``.
    claim : dict
        ``statement``, ``reached`` (per load and optimiser) and the numbers.
    searches : dict
        ``"<method> <load> kg" -> ModelFreeResult.to_dict()``.
    settings : dict
    """

    rows: list[dict[str, Any]]
    claim: dict[str, Any]
    searches: dict[str, Any]
    settings: dict[str, Any]

    def document(self) -> dict[str, Any]:
        """Rows, claim, the searches' best parameters and histories, settings."""
        return {
            "rows": self.records(),
            "claim": self.claim,
            "searches": self.searches,
            "settings": self.settings,
        }


def _tacit(load: float, threads: int | None) -> dict[str, Any]:
    spec = RunSpec.from_dict(
        {"controller": "tacit", "load_kg": load, "duration_s": PAPER_DURATION}
    )
    start = time.perf_counter()
    res = simulate_batch([spec], record="cycles", threads=threads)
    wall = time.perf_counter() - start
    cols = res.cycle_columns()
    return {
        "energy_j": float(cols["energy_j"][-1]),
        "error_rms_m": float(cols["error_rms_m"][-1]),
        "evaluations": 1,
        "wall_time_s": wall,
        "status": res.status[0]["status"],
    }


def _search_row(r: ModelFreeResult) -> dict[str, Any]:
    return {
        "energy_j": r.energy_j,
        "error_rms_m": r.error_rms_m,
        "evaluations": r.evaluations,
        "wall_time_s": r.wall_time_s,
        "cost_j": r.cost,
        "start_cost_j": r.start_cost,
        "status": r.status,
    }


def modelfree(
    *,
    quick: bool = False,
    seed: int = 1,
    budget: int | None = None,
    error_weight: float = 1000.0,
    threads: int | None = None,
    optimum: Any = None,
    progress: Callable[[str], Any] | None = None,
) -> ModelFreeReport:
    """Run the comparison (module docstring).

    Parameters
    ----------
    quick : bool
        :data:`QUICK` instead of :data:`FULL` (small budgets, short runs).
    seed : int
        CMA-ES's seed, >= 0.
    budget : int, optional
        Plant evaluations of each search (default: the grid's ``gains_budget``
        and ``torque_budget``).
    error_weight : float
        ``w`` of the cost [J/m].
    threads : int, optional
        numba threads of the batches.
    optimum : Table2, optional
        A Table 2 already computed (:func:`tacitarm.experiments.table2.table2`)
        with the grid's intervals; default: solved here (needs casadi; without
        it the optimum's rows say so).
    progress : callable, optional
        Called with one line at each step.
    """
    missing = cma_missing()
    if missing is not None:
        raise ParameterError(
            f"reproduce modelfree needs cma ({missing}); install it with "
            "pip install 'tacitarm[modelfree]'"
        )
    grid = QUICK if quick else FULL
    seed = integer("seed", seed, minimum=0)
    if budget is not None:
        budget = integer("budget", budget, minimum=2)
    base = {"seed": seed, "error_weight": error_weight, "last_cycles": grid["last_cycles"],
            "threads": threads}  # fmt: skip
    gains_settings = ModelFreeSettings(**base, budget=budget or grid["gains_budget"])
    torque_settings = ModelFreeSettings(**base, budget=budget or grid["torque_budget"])

    def note(msg: str) -> None:
        if progress is not None:
            progress(msg)

    opt_rows: dict[float, dict[str, Any]] = {}
    opt_reason = None
    if optimum is None:
        opt_reason = casadi_missing()
        if opt_reason is None:
            note("model-based optimum (Table 2)")
            optimum = table2(OptimalControlSettings(n_intervals=grid["n_intervals"]))
    if optimum is not None:
        if optimum.settings.get("n_intervals") != grid["n_intervals"]:
            raise ParameterError(
                f"optimum has {optimum.settings.get('n_intervals')} intervals; this comparison "
                f"uses {grid['n_intervals']}"
            )
        opt_rows = {float(r["load_kg"]): r for r in optimum.rows}

    rows: list[dict[str, Any]] = []
    searches: dict[str, Any] = {}
    for load in PAPER_LOADS:
        note(f"tacit learning, {load:g} kg")
        rows.append({"load_kg": load, "method": "tacit", **_tacit(load, threads)})
        note(f"CMA-ES on the gains, {load:g} kg")
        g = optimise_gains(load, gains_settings, duration_s=grid["duration_s"], progress=progress)
        searches[f"cma_gains {load:g} kg"] = g.to_dict()
        rows.append({"load_kg": load, "method": "cma_gains", **_search_row(g)})
        note(f"CMA-ES on the torque profile, {load:g} kg")
        t = optimise_torque_profile(
            load,
            torque_settings,
            n_intervals=grid["n_intervals"],
            cycles=grid["cycles"],
            progress=progress,
        )
        searches[f"cma_torque {load:g} kg"] = t.to_dict()
        rows.append({"load_kg": load, "method": "cma_torque", **_search_row(t)})
        o = opt_rows.get(float(load))
        if o is not None and o["replay_status"] != "ok":  # a failed replay is no optimum
            opt_reason, o = f"the optimum's replay is {o['replay_status']}", None
        rows.append(
            {
                "load_kg": load,
                "method": "optimum",
                "energy_j": None if o is None else o["energy_j"],
                "error_rms_m": None if o is None else o["error_rms_m"],
                "evaluations": None,
                "iterations": None if o is None else o["iterations"],
                "wall_time_s": None if o is None else o["solve_time_s"],
                "status": (
                    f"missing ({opt_reason or 'no optimum given'})"
                    if o is None
                    else o["replay_status"]
                ),
            }
        )
    rows = [{**_EMPTY, **r} for r in rows]
    settings = {
        "quick": quick,
        "seed": seed,
        "error_weight": error_weight,
        "gains_budget": gains_settings.budget,
        "torque_budget": torque_settings.budget,
        **{k: grid[k] for k in ("duration_s", "n_intervals", "cycles", "last_cycles")},
        "energy_band": ENERGY_BAND,
        "threads": threads,
    }
    return ModelFreeReport(rows, _claim(rows), searches, settings)


_EMPTY = {
    "energy_j": None,
    "error_rms_m": None,
    "evaluations": None,
    "iterations": None,
    "wall_time_s": None,
    "cost_j": None,
    "start_cost_j": None,
    "status": "ok",
}


def _pct(a: float, b: float) -> str:
    return f"{100.0 * (a - b) / b:+.1f} %"


def _claim(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Does a model-free optimiser with a cost reach the optimum's energy; where is tacit?"""
    by = {(r["load_kg"], r["method"]): r for r in rows}
    parts, reached, numbers = [], {}, {}
    for load in PAPER_LOADS:
        opt, tac = by[(load, "optimum")], by[(load, "tacit")]
        if opt["energy_j"] is None:
            parts.append(f"at {load:g} kg there is no model-based optimum to compare with")
            continue
        e_opt, e_tac = opt["energy_j"], tac["energy_j"]
        found = {}
        for m in ("cma_gains", "cma_torque"):
            r = by[(load, m)]
            ok = (
                r["energy_j"] is not None
                and r["energy_j"] == r["energy_j"]
                and r["energy_j"] <= (1 + ENERGY_BAND) * e_opt
                and r["error_rms_m"] <= tac["error_rms_m"]
            )
            found[m] = bool(ok)
        reached[f"{load:g}"] = found
        best = min(
            ("cma_gains", "cma_torque"),
            key=lambda m: (
                by[(load, m)]["energy_j"]
                if by[(load, m)]["energy_j"] is not None
                else float("inf")
            ),
        )
        e_mf = by[(load, best)]["energy_j"]
        numbers[f"{load:g}"] = {
            "optimum_energy_j": e_opt,
            "tacit_energy_j": e_tac,
            "best_model_free": best,
            "best_model_free_energy_j": e_mf,
            "tacit_vs_optimum": (e_tac - e_opt) / e_opt,
            "tacit_vs_model_free": (e_tac - e_mf) / e_mf,
            "model_free_vs_optimum": (e_mf - e_opt) / e_opt,
        }
        which = [m for m, ok in found.items() if ok]
        verdict = f"reached by {', '.join(which)}" if which else "reached by neither CMA-ES search"
        parts.append(
            f"at {load:g} kg the optimum's {e_opt:.2f} J is {verdict} (gains "
            f"{_fmt_e(by[(load, 'cma_gains')])}, torque profile "
            f"{_fmt_e(by[(load, 'cma_torque')])}); tacit learning's {e_tac:.2f} J is "
            f"{_pct(e_tac, e_opt)} from the optimum and {_pct(e_tac, e_mf)} from the best "
            f"model-free ({best}, {e_mf:.2f} J)"
        )
    statement = (
        "A model-free optimiser with a cost reaches the model-based optimum's energy when its "
        f"last-cycle energy is within +{100 * ENERGY_BAND:g} % of the optimum's (replay, "
        "feedback included) at an error no larger than tacit learning's: " + "; ".join(parts) + "."
    )
    all_found = [ok for f in reached.values() for ok in f.values()]
    return {
        "statement": statement,
        "band": ENERGY_BAND,
        "reached": reached,
        "any_reached": any(all_found),
        "numbers": numbers,
    }


def _fmt_e(r: dict[str, Any]) -> str:
    if r["energy_j"] is None or r["energy_j"] != r["energy_j"]:
        return "failed"
    return f"{r['energy_j']:.2f} J at {r['error_rms_m']:.4f} m"
