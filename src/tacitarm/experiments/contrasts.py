"""The paper's contrast run: PD, tacit learning and feedback-error learning side by side.

The paper argues against feedback-error learning (FEL) without running it.
Here it runs, with two desired joint trajectories for the redundant arm,
both made outside the controller (the controller only reads them by phase):

``"fel_ik"``: FEL (a), inverse kinematics
    The target path mapped into joint space by the pseudo-inverse of the
    Jacobian with a null-space pull to the neutral posture (0, 90, 0) deg,
    integrated along the path until the motion repeats (:func:`ik_desired`).
    Uses only forward kinematics (the segment lengths).
``"fel_optimal"``: FEL (b), cost-function based optimisation
    The minimum-energy periodic optimum of :mod:`tacitarm.optimal.periodic`
    for the loaded arm (the "FEL together with cost-function based
    optimisation" of the paper's introduction; model-based, needs casadi):
    :func:`optimal_desired`.

:func:`contrasts` runs the four controllers at each load and reports, per
controller and load, Table 1's per-cycle measures at the last cycle and how
fast each learns.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tacitarm import _validation as v
from tacitarm._report import Report
from tacitarm.controllers.fel import DesiredTrajectory, FELController, FELGains
from tacitarm.experiments._contrast_desired import DESIRED_NODES as DESIRED_NODES
from tacitarm.experiments._contrast_desired import ik_desired, optimal_desired
from tacitarm.experiments._contrast_desired import ik_rate as ik_rate
from tacitarm.experiments._contrast_desired import ik_residuals as ik_residuals
from tacitarm.experiments._contrast_desired import rk4_step as rk4_step
from tacitarm.metrics.cycles import ENERGY_READINGS, CycleMetrics, cycle_metrics
from tacitarm.optimal.casadi_dynamics import import_casadi
from tacitarm.optimal.periodic import OptimalControlError, OptimalControlSettings, solve_periodic
from tacitarm.paper import (
    PAPER_DURATION,
    PAPER_LOADS,
    START_POSTURE,
    make_controller,
    paper_arm,
    paper_task,
)
from tacitarm.paper import published as paper
from tacitarm.result import SimulationResult
from tacitarm.simulation.simulate import simulate

__all__ = [
    "CONTRAST_CONTROLLERS",
    "CONTROLLER_LABELS",
    "Contrasts",
    "contrasts",
    "ik_desired",
    "learning_cycles",
    "optimal_desired",
]

#: Controllers of the contrast, in the order of the tables and figures.
CONTRAST_CONTROLLERS = ("pd", "tacit", "fel_ik", "fel_optimal")
#: Labels for tables and figures.
CONTROLLER_LABELS = {
    "pd": "PD (eq. 1)",
    "tacit": "tacit learning (eq. 2)",
    "fel_ik": "FEL (a): IK, null-space pull",
    "fel_optimal": "FEL (b): minimum-energy optimum",
}
#: "Learnt" means within this fraction of the way from the first to the final error [-].
LEARN_FRACTION = 0.1


# --- learning speed ---------------------------------------------------------------------
def learning_cycles(error: np.ndarray, fraction: float = LEARN_FRACTION) -> dict[str, int | None]:
    """How many cycles a run takes to learn, from its per-cycle error.

    Parameters
    ----------
    error : array_like, shape (K,)
        Per-cycle RMS error [m].
    fraction : float
        Tolerance [-], in (0, 1).

    Returns
    -------
    dict
        ``cycles_to_learn``: the first cycle (1-based) from which the error
        stays within ``fraction`` of the way from the first cycle's error to
        the final one (``e_c - e_K <= fraction (e_1 - e_K)`` for all later
        cycles); ``cycles_within_10pct``: the first cycle from which it stays
        within ``fraction`` of the final error itself (``|e_c - e_K| <=
        fraction e_K``). ``None`` for an empty or non-finite record.
    """
    e = np.asarray(error, dtype=float)
    f = v.real("fraction", fraction, positive=True, maximum=1.0)
    if e.size == 0 or not np.all(np.isfinite(e)):
        return {"cycles_to_learn": None, "cycles_within_10pct": None}

    def first_from(ok: np.ndarray) -> int:
        bad = np.flatnonzero(~ok)  # the last cycle is always ok
        return 1 if bad.size == 0 else int(bad[-1]) + 2

    final = e[-1]
    span = max(e[0] - final, 0.0)
    return {
        "cycles_to_learn": first_from(e - final <= f * span + 1e-15),
        "cycles_within_10pct": first_from(np.abs(e - final) <= f * final + 1e-15),
    }


# --- the experiment -------------------------------------------------------------------------
@dataclass(frozen=True)
class Contrasts(Report):
    """The contrast of PD, tacit learning and FEL (a), (b) at each load.

    Attributes
    ----------
    rows : list of dict
        One per controller and load (see :meth:`records`).
    metrics : dict
        ``(controller, load_kg) -> CycleMetrics`` of the full runs.
    settings : dict
        How the runs were made.
    notes : list of str
        What was skipped and why (for example FEL (b) without casadi).
    desired : dict
        ``(controller, load_kg) -> DesiredTrajectory`` of the FEL runs.
    """

    rows: list[dict[str, Any]]
    metrics: dict[tuple[str, float], CycleMetrics]
    settings: dict[str, Any]
    notes: list[str]
    desired: dict[tuple[str, float], DesiredTrajectory]

    @property
    def labels(self) -> dict[str, str]:
        """Legend label of each controller that ran (:data:`CONTROLLER_LABELS`)."""
        return {c: CONTROLLER_LABELS[c] for c in self.controllers}

    @property
    def controllers(self) -> tuple[str, ...]:
        """Controllers that ran, in :data:`CONTRAST_CONTROLLERS` order."""
        ran = {c for c, _ in self.metrics}
        return tuple(c for c in CONTRAST_CONTROLLERS if c in ran)

    @property
    def loads(self) -> tuple[float, ...]:
        """Loads [kg] (as the paper states them), in the order run."""
        return tuple(self.settings["loads"])

    def row(self, controller: str, load_kg: float) -> dict[str, Any]:
        """The row of ``controller`` at ``load_kg`` [kg]."""
        for r in self.rows:
            if r["controller"] == controller and r["load_kg"] == load_kg:
                return r
        raise v.ParameterError(
            f"(controller, load_kg) must be one of "
            f"{[(r['controller'], r['load_kg']) for r in self.rows]}, "
            f"got {(controller, load_kg)!r}"
        )

    def records(self) -> list[dict[str, Any]]:
        """Rows as plain dicts (the ``--format json`` output)."""
        return [dict(r) for r in self.rows]


def _row(controller: str, load: float, m: CycleMetrics, health: dict[str, str]) -> dict:
    """Table 1's keys at the last cycle, plus the learning speed and the per-cycle series."""
    i = len(m) - 1
    var = m.variability
    t_end = float(m.t_end[i])
    ref = None
    if controller in ("pd", "tacit"):
        ref = paper.TABLE1.get(load, {}).get(t_end, {}).get(controller)
    pe = pE = pev = pEv = pff = pffv = pfb = pfbv = None
    if ref is not None and controller == "tacit":
        (pe, pev), (pE, pEv), (pff, pffv), (pfb, pfbv) = ref
    elif ref is not None:
        pe, pE = ref

    def f(x) -> float | None:
        return None if x is None else float(x)

    speed = learning_cycles(m.error_rms)
    period = float(m.t_end[0]) if len(m) else None
    return {
        "load_kg": load,
        "time_s": t_end,
        "controller": controller,
        "error_rms_m": float(m.error_rms[i]),
        "energy_j": float(m.energy[i]),
        "energy_ff_j": float(m.energy_ff[i]),
        "energy_fb_j": float(m.energy_fb[i]),
        "share_ff": float(m.share_ff[i]),
        "share_fb": float(m.share_fb[i]),
        "error_var_m": float(var["error_rms"][i]),
        "energy_var_j": float(var["energy"][i]),
        "energy_ff_var_j": float(var["energy_ff"][i]),
        "energy_fb_var_j": float(var["energy_fb"][i]),
        "correlation": float(m.correlation[i]),
        "paper_error_rms_m": f(pe),
        "paper_energy_j": f(pE),
        "paper_energy_ff_j": f(pff),
        "paper_energy_fb_j": f(pfb),
        "paper_error_var_m": f(pev),
        "paper_energy_var_j": f(pEv),
        "paper_energy_ff_var_j": f(pffv),
        "paper_energy_fb_var_j": f(pfbv),
        "error_first_m": float(m.error_rms[0]),
        "energy_first_j": float(m.energy[0]),
        "cycles_to_learn": speed["cycles_to_learn"],
        "cycles_within_10pct": speed["cycles_within_10pct"],
        "learn_time_s": (
            None
            if speed["cycles_to_learn"] is None or period is None
            else speed["cycles_to_learn"] * period
        ),
        "health": dict(health),
        "per_cycle": {
            "t_end_s": m.t_end.tolist(),
            "error_rms_m": m.error_rms.tolist(),
            "energy_j": m.energy.tolist(),
            "share_fb": m.share_fb.tolist(),
        },
    }


def fel_controller(desired: DesiredTrajectory, gains: FELGains | None = None) -> FELController:
    """The FEL controller of the contrast: ``desired`` with ``gains`` (the defaults)."""
    return FELController(desired, gains)


def contrasts(
    loads: Sequence[float] = PAPER_LOADS,
    duration: float = PAPER_DURATION,
    *,
    controllers: Sequence[str] = CONTRAST_CONTROLLERS,
    engine: str = "native",
    integrator: str = "semi_implicit_euler",
    dt: float = 1e-3,
    com: str = "de_leva",
    energy: str = "abs_work",
    fel_gains: FELGains | None = None,
    optimal_settings: Any = None,
    progress: Callable[[str], None] | None = None,
) -> Contrasts:
    """Run PD, tacit learning, FEL (a) and FEL (b) at each load and compare them.

    Parameters
    ----------
    loads : sequence of float
        Hand loads as the paper states them [kg], >= 0 (scaled by 0.3 like the arm).
    duration : float
        Simulated time of each run [s], at least one cycle (2 s).
    controllers : sequence of str
        Any of :data:`CONTRAST_CONTROLLERS`.
    engine, integrator, dt
        Simulation settings (see :func:`tacitarm.simulate`); dt in [s].
    com : {"de_leva", "mid"}
        Centres of mass of the arm.
    energy : str
        Energy reading (see :mod:`tacitarm.metrics.cycles`).
    fel_gains : FELGains, optional
        Gains of both FEL controllers (the defaults of :class:`FELGains`).
    optimal_settings : OptimalControlSettings, optional
        Settings of FEL (b)'s optimisation (the defaults of
        :class:`tacitarm.optimal.periodic.OptimalControlSettings`).
    progress : callable, optional
        Called with a short message before each run or solve.

    Returns
    -------
    Contrasts
        FEL (b) is left out, with a note, when casadi is not installed or the
        optimiser fails.

    Notes
    -----
    Short runs do not settle; the runs' warnings are caught and kept in each
    row's ``health`` instead of being issued.
    """
    loads = tuple(v.real("load [kg]", x, nonnegative=True) for x in loads)
    if not loads:
        raise v.ParameterError("loads [kg] must hold at least one load, got none")
    duration = v.real("duration [s]", duration, positive=True)
    task = paper_task()
    if duration < task.period:
        raise v.ParameterError(
            f"duration [s] must cover at least one cycle of {task.period:g} s, got {duration!r}"
        )
    if isinstance(controllers, str):
        controllers = (controllers,)
    wanted = tuple(v.choice("controller", c, CONTRAST_CONTROLLERS) for c in controllers)
    if not wanted:
        raise v.ParameterError(f"controllers must name some of {list(CONTRAST_CONTROLLERS)}")
    v.choice("energy", energy, ENERGY_READINGS)
    if fel_gains is not None and not isinstance(fel_gains, FELGains):
        raise v.ParameterError(f"fel_gains must be a FELGains or None, got {v._fmt(fel_gains)}")
    if progress is not None and not callable(progress):
        raise v.ParameterError(f"progress must be a callable or None, got {v._fmt(progress)}")

    def say(msg: str) -> None:
        if progress is not None:
            progress(msg)

    notes: list[str] = []
    solver = None
    if "fel_optimal" in wanted:
        try:
            import_casadi()

            solver = (solve_periodic, OptimalControlError, OptimalControlSettings)
        except ImportError:
            notes.append(
                "FEL (b) skipped: its desired trajectory is the minimum-energy optimum of "
                "tacitarm.optimal, which needs casadi (pip install casadi)"
            )
    metrics: dict[tuple[str, float], CycleMetrics] = {}
    rows: list[dict[str, Any]] = []
    desired_all: dict[tuple[str, float], DesiredTrajectory] = {}
    desired_info: dict[str, str] = {}
    ik = None
    previous = None
    for load in loads:
        arm = paper_arm(load, com=com)
        for ctrl in wanted:
            if ctrl in ("pd", "tacit"):
                controller = make_controller(ctrl)
            elif ctrl == "fel_ik":
                if ik is None:
                    say("contrasts: inverse kinematics of FEL (a)")
                    ik = ik_desired(arm, task)
                    res = ik_residuals(ik, arm, task)
                    desired_info["fel_ik"] = (
                        f"pseudo-inverse with null-space pull to (0, 90, 0) deg; endpoint "
                        f"{res['endpoint_rms_m']:.2e} m RMS from the target, "
                        f"{res['neutral_rms_rad']:.3f} rad RMS from neutral"
                    )
                desired = ik
                controller = fel_controller(desired, fel_gains)
            else:
                if solver is None:
                    continue
                solve, failure, settings_cls = solver
                say(f"contrasts: minimum-energy optimum of FEL (b) at {load:g} kg")
                try:
                    sol = solve(
                        arm,
                        task,
                        optimal_settings if optimal_settings is not None else settings_cls(),
                        initial=previous,
                    )
                except failure as exc:
                    notes.append(f"FEL (b) at {load:g} kg skipped: the optimiser failed: {exc}")
                    continue
                previous = sol
                desired = optimal_desired(sol)
                res = ik_residuals(desired, arm, task)
                desired_info[f"fel_optimal {load:g} kg"] = (
                    f"{sol.settings.cost} optimum ({sol.settings.n_intervals} intervals, "
                    f"energy {sol.energy:.2f} J, {sol.status}); endpoint "
                    f"{res['endpoint_rms_m']:.2e} m RMS from the target, "
                    f"{res['neutral_rms_rad']:.3f} rad RMS from neutral"
                )
                controller = fel_controller(desired, fel_gains)
            if ctrl.startswith("fel"):
                desired_all[(ctrl, load)] = desired
            say(f"contrasts: {ctrl} at {load:g} kg on {engine}")
            result = _run(arm, controller, task, duration, engine, integrator, dt, ctrl)
            m = cycle_metrics(result, energy=energy)
            if len(m) == 0:
                raise v.ParameterError(
                    f"duration [s] = {duration!r} holds no whole cycle of {task.period:g} s"
                )
            metrics[(ctrl, load)] = m
            rows.append(_row(ctrl, load, m, result.health))
    settings = {
        "loads": list(loads),
        "duration": duration,
        "engine": engine,
        "integrator": integrator,
        "dt": dt,
        "com": com,
        "energy": energy,
        "controllers": [c for c in CONTRAST_CONTROLLERS if c in wanted],
        "fel_gains": (fel_gains or FELGains()).to_dict(),
        "desired": desired_info,
    }
    return Contrasts(rows, metrics, settings, notes, desired_all)


def _run(arm, controller, task, duration, engine, integrator, dt, name) -> SimulationResult:
    """One run, its warnings kept in ``result.health`` rather than issued."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", v.TacitarmWarning)
        return simulate(
            arm,
            controller,
            task,
            START_POSTURE,
            duration=duration,
            engine=engine,
            integrator=integrator,
            dt=dt,
            meta={"controller_name": name},
        )
