"""The paper's runs: the nine 70 s runs that its tables, figures and claims are read from."""

from __future__ import annotations

import logging
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from tacitarm import _validation as v
from tacitarm.metrics.cycles import ENERGY_READINGS, CycleMetrics, cycle_metrics
from tacitarm.paper import (
    CONTROLLER_NAMES,
    PAPER_DURATION,
    PAPER_LOADS,
    paper_task,
    scenario,
)
from tacitarm.result import SimulationResult
from tacitarm.simulation import SimulationSettings

log = logging.getLogger(__name__)

__all__ = ["PaperRuns", "run_paper"]

Progress = Callable[[str], None] | None


@dataclass(frozen=True)
class PaperRuns:
    """Every run the figures and claims need, with its metrics.

    Attributes
    ----------
    results, metrics : dict
        ``(controller, load_kg) -> SimulationResult / CycleMetrics`` of the 70 s runs.
    directions : list of (SimulationResult, CycleMetrics)
        Tacit learning on the three tilted lines (0 kg).
    settings : dict
        The settings every run and its metrics used: ``engine``, ``com``,
        ``dt`` [s], ``integrator`` and ``energy`` (the energy reading).
    """

    results: dict[tuple[str, float], SimulationResult]
    metrics: dict[tuple[str, float], CycleMetrics]
    directions: list[tuple[SimulationResult, CycleMetrics]]
    settings: dict[str, Any] = field(default_factory=dict)


def _check_dt(dt: Any) -> float:
    dt = v.real("dt [s]", dt, positive=True)
    period = paper_task().period
    if v.whole_steps(period, dt, minimum=2) is None:
        raise v.ParameterError(
            f"dt [s] must divide the {period:g} s reaching cycle into a whole number (>= 2) "
            f"of steps (e.g. 1e-3, 5e-4, 2e-3), got {dt!r}"
        )
    return dt


def run_paper(
    *,
    engine: str = "native",
    com: str = "de_leva",
    dt: float = 1e-3,
    integrator: str = "semi_implicit_euler",
    energy: str = "abs_work",
    progress: Progress = None,
) -> PaperRuns:
    """Run the nine 70 s runs (3 controllers x 2 loads, 3 directions) and their metrics.

    Parameters
    ----------
    engine : str
        Physics engine, ``"native"`` or ``"mujoco"``.
    com : {"de_leva", "mid"}
        Centres of mass of the paper's arm.
    dt : float
        Step [s], > 0, a whole number of steps per 2 s cycle (the paper: 1e-3).
    integrator : str
        ``"semi_implicit_euler"`` (default) or ``"rk4"``.
    energy : str
        The energy reading of the metrics, one of
        :data:`tacitarm.metrics.cycles.ENERGY_READINGS`.
    progress : callable, optional
        Called with one line before each run.

    Returns
    -------
    PaperRuns
        With every setting above in ``settings``.

    Raises
    ------
    ParameterError
        For a setting out of range, before any run starts.
    """
    dt = _check_dt(dt)
    settings = SimulationSettings(duration=PAPER_DURATION, dt=dt, integrator=integrator,
                                  engine=engine)  # fmt: skip
    energy = v.choice("energy", energy, ENERGY_READINGS)
    scenario("pd-0kg", com=com)  # validates com
    if progress is not None and not callable(progress):
        raise v.ParameterError(f"progress must be a callable or None, got {v._fmt(progress)}")
    sim = {"dt": settings.dt, "integrator": settings.integrator, "engine": settings.engine}
    results, metrics, directions = {}, {}, []
    names = [(c, ld) for ld in PAPER_LOADS for c in CONTROLLER_NAMES]
    total = len(names) + 3
    for i, (ctrl, load) in enumerate(names):
        if progress:
            progress(f"run {i + 1}/{total}: {ctrl} at {load:g} kg")
        res = _quiet_run(scenario(f"{ctrl}-{load:g}kg", com=com), sim)
        results[(ctrl, load)] = res
        metrics[(ctrl, load)] = cycle_metrics(res, energy=energy)
    for d in range(3):
        if progress:
            progress(f"run {len(names) + d + 1}/{total}: tacit, direction {d + 1}")
        res = _quiet_run(scenario(f"tacit-direction{d + 1}", com=com), sim)
        directions.append((res, cycle_metrics(res, energy=energy)))
    return PaperRuns(results, metrics, directions, {"com": com, "energy": energy, **sim})


def _quiet_run(sc, sim):
    """Run a scenario; what looks wrong goes to the log and stays on ``result.health``.

    Some of the paper's runs fail here (direction 2 spins the elbow): the
    claims and the report show it from ``health``, so the warnings that
    :func:`tacitarm.simulate` issues are logged instead of repeated.
    """

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", v.TacitarmWarning)
        res = sc.run(**sim)
    for code, message in res.health.items():
        log.info("%s: %s: %s", sc.name, code, message)
    return res
