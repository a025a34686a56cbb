"""Model-free baselines with a cost: CMA-ES with the plant in the loop.

Tacit learning minimises no cost; the model-based optimum of
:mod:`tacitarm.optimal.periodic` minimises one with the plant's equations.
The baselines here minimise a cost with neither: CMA-ES (the ``cma``
package, ``pip install 'tacitarm[modelfree]'``) proposes parameters, the
simulated plant runs them (a whole population as one compiled batch), and
only the measured per-cycle metrics come back. No model is evaluated.

The cost
--------
For a run, with the cycles' endpoint error ``e_c`` (RMS, [m]) and energy
``E_c`` (``2 pi sum_i integral |tau_i qd_i| dt`` of the applied torque,
feedback and feedforward, [J]; the ``energy_j`` of
:meth:`tacitarm.BatchResult.cycle_columns`) over its last ``m`` complete
cycles (``last_cycles``, default 5),

``J = mean_c E_c + w mean_c e_c``  [J],

with ``w`` the ``error_weight`` [J/m] (default 1000 J/m: one millimetre of
RMS error costs as much as one joule). A run that diverges, completes fewer
than ``m`` cycles, or that the simulation's step check refuses costs
:data:`PENALTY` [J].

The two searches
----------------
:func:`optimise_gains`
    The gains of a controller (default tacit learning, eq. 2) over a whole
    run (default the paper's 70 s): ``log10 k`` [N/m], ``log10 A_wrist``
    [N m/rad] (the paper's ``A = diag(0, 0, A_wrist)``), ``log10 B``
    [N m s/rad] and ``log10 C`` [1/s], started at the paper's values
    (eq. 4) and bounded by :data:`GAIN_BOUNDS`. One :func:`tacitarm.simulate_batch`
    call per generation.
:func:`optimise_torque_profile`
    A periodic torque profile on the paper's line, parametrised as the
    model-based optimum is (:class:`~tacitarm.optimal.periodic.OptimalSolution`):
    one torque per joint held over each of ``n_intervals`` (50) equal
    intervals of the 2 s cycle, ``3 n_intervals`` numbers [N m], started at
    zero. It is applied as an external torque (a :class:`tacitarm.Session` of
    one lane per candidate, advanced one interval at a time) with the
    ``"pd"`` controller as feedback: eq. 1 with the paper's gains about the
    neutral posture, the feedback Table 2's replay of the optimum uses
    without its orbit (``evaluate_solution(..., feedback="neutral")``, the
    one replay that needs no model); ``feedback="none"`` uses the
    ``"external"`` controller (the torque alone). The runs start at the
    paper's start posture and last ``cycles`` (10, as Table 2's replays)
    periods.

Both are seeded: the same seed and settings give the same bits (CMA-ES
draws from its own seeded generator; the simulation is deterministic per
lane, whatever the number of threads).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from tacitarm import _validation as v
from tacitarm.optimal._modelfree_base import (
    FEEDBACK,
    GAIN_BOUNDS,
    GAIN_PARAMETERS,
    PENALTY,
    STARTS,
    ModelFreeResult,
    ModelFreeSettings,
    _batch_costs,
    _checked_settings,
    _costs,
    _import_cma,
    _search,
    cma_missing,
    population,
)
from tacitarm.simulation.batch import simulate_batch
from tacitarm.simulation.session import Session
from tacitarm.spec.runspec import RunSpec

__all__ = [
    "GAIN_BOUNDS",
    "GAIN_PARAMETERS",
    "PENALTY",
    "ModelFreeResult",
    "ModelFreeSettings",
    "cma_missing",
    "optimise_gains",
    "optimise_torque_profile",
]


def _gains_of(x: np.ndarray, names: Sequence[str], base: Mapping[str, Any]) -> dict[str, Any]:
    gains = dict(base)
    for name, value in zip(names, x, strict=True):
        g = float(10.0**value)
        gains[name] = [0.0, 0.0, g] if name == "A" else g
    return gains


def optimise_gains(
    load_kg: float = 0.0,
    settings: ModelFreeSettings | Mapping[str, Any] | None = None,
    *,
    controller: str = "tacit",
    parameters: Sequence[str] = GAIN_PARAMETERS,
    duration_s: float = 70.0,
    spec: Mapping[str, Any] | None = None,
    progress: Callable[[str], Any] | None = None,
) -> ModelFreeResult:
    """CMA-ES on a controller's gains, the plant in the loop (module docstring).

    Parameters
    ----------
    load_kg : float
        Hand load as the paper states it [kg].
    settings : ModelFreeSettings or mapping, optional
        Budget, seed, cost weight (see :class:`ModelFreeSettings`).
    controller : str
        A registered controller with the paper's gains table (``"tacit"``,
        ``"pd"``, ``"high_gain_pd"``).
    parameters : sequence of str
        Which of :data:`GAIN_PARAMETERS` to search (the others stay the paper's).
    duration_s : float
        Length of each run [s]; at least ``last_cycles`` cycles.
    spec : mapping, optional
        More keys of the run's table (:class:`tacitarm.RunSpec`), for example
        ``{"dt_s": 0.002}``.
    progress : callable, optional
        Called with one line after each generation.

    Returns
    -------
    ModelFreeResult
        ``best`` holds the run's ``gains`` table.
    """
    settings = _checked_settings(settings)
    names = _parameter_names(parameters)
    extra = dict(spec or {})
    base = RunSpec.from_dict(
        {**extra, "controller": controller, "load_kg": load_kg, "duration_s": duration_s}
    )
    period = 1.0 / float(base.task["frequency_hz"])
    _enough_cycles(duration_s, period, settings)
    cma = _import_cma()
    start = time.perf_counter()
    base_gains = base.gains
    x0 = np.array(
        [math.log10(base_gains[n][2] if n == "A" else base_gains[n]) for n in names], dtype=float
    )
    lo = np.log10([GAIN_BOUNDS[n][0] for n in names])
    hi = np.log10([GAIN_BOUNDS[n][1] for n in names])
    x0 = np.clip(x0, lo, hi)

    def specs_of(X: np.ndarray) -> list[RunSpec]:
        return [base.replace(gains=_gains_of(x, names, base_gains)) for x in X]

    def evaluate(X: np.ndarray) -> np.ndarray:
        return _batch_costs(specs_of(X), settings)[0]

    start_cost = float(evaluate(x0[None, :])[0])
    best_x, best_f, evals, gens, history = _search(
        cma, x0, evaluate, settings, bounds=(lo, hi), stds=None, progress=progress,
        label=f"CMA-ES gains {load_kg:g} kg",
    )  # fmt: skip
    if start_cost <= best_f:
        best_x, best_f = x0, start_cost
    best_spec = specs_of(best_x[None, :])[0]
    cost, energy, error = _batch_costs([best_spec], settings)
    status = "ok" if cost[0] < PENALTY else "diverged or refused"
    return ModelFreeResult(
        kind="gains",
        load_kg=float(load_kg),
        energy_j=float(energy[0]),
        error_rms_m=float(error[0]),
        cost=float(best_f),
        start_cost=start_cost,
        evaluations=evals,
        generations=gens,
        wall_time_s=time.perf_counter() - start,
        best=best_spec.gains,
        history=history,
        settings=settings,
        spec=best_spec.to_dict(),
        status=status,
    )


def _parameter_names(parameters: Sequence[str]) -> tuple[str, ...]:
    if isinstance(parameters, str) or not isinstance(parameters, Sequence) or not parameters:
        raise v.ParameterError(
            f"parameters must be a non-empty sequence of {list(GAIN_PARAMETERS)}, "
            f"got {parameters!r:.80}"
        )
    for p in parameters:
        if p not in GAIN_BOUNDS:
            raise v.ParameterError(
                f"parameters: unknown parameter {p!r}; the gains searched are "
                f"{list(GAIN_PARAMETERS)}{v.did_you_mean(str(p), GAIN_PARAMETERS)}"
            )
    if len(set(parameters)) != len(parameters):
        raise v.ParameterError(f"parameters names a gain twice: {list(parameters)}")
    return tuple(parameters)


def _enough_cycles(duration_s: float, period: float, settings: ModelFreeSettings) -> None:
    duration_s = v.real("duration_s [s]", duration_s, positive=True)
    cycles = math.floor(duration_s / period + 1e-9)
    if cycles < settings.last_cycles:
        raise v.ParameterError(
            f"duration_s [s] {duration_s:g} holds {cycles} cycles of {period:g} s, fewer than "
            f"last_cycles = {settings.last_cycles} that the cost averages"
        )


# --- torque profile ---------------------------------------------------------------------------


def optimise_torque_profile(
    load_kg: float = 0.0,
    settings: ModelFreeSettings | Mapping[str, Any] | None = None,
    *,
    n_intervals: int = 50,
    cycles: int = 10,
    feedback: str = "pd",
    start: str = "feedback",
    torque_bound_nm: float = 5.0,
    spec: Mapping[str, Any] | None = None,
    progress: Callable[[str], Any] | None = None,
) -> ModelFreeResult:
    """CMA-ES on a periodic torque profile, the plant in the loop (module docstring).

    Parameters
    ----------
    load_kg : float
        Hand load as the paper states it [kg].
    settings : ModelFreeSettings or mapping, optional
        Budget, seed, cost weight. ``sigma0`` multiplies the per-joint scale:
        the RMS feedback torque of the start run (zero profile) in its last
        cycle, measured on the plant (at least 0.01 N m).
    n_intervals : int
        Intervals of the cycle, one torque per joint held over each (the
        model-based optimum's 50); ``period / n_intervals`` must be whole steps.
    cycles : int
        Periods of each run, from the paper's start posture; >= ``last_cycles``.
    feedback : {"pd", "none"}
        The feedback beside the profile: eq. 1 with the paper's gains about the
        neutral posture, or none (the ``"external"`` controller).
    start : {"feedback", "zero"}
        The first mean of the search: ``"feedback"`` (default) the feedback
        torque of the zero-profile run's last cycle, averaged over each
        interval (measured on the plant, as one step of iterative learning
        control would take it; zero with ``feedback="none"``), or zeros.
    torque_bound_nm : float
        Bound of every torque of the profile, ``|tau| <= bound`` [N m].
    spec : mapping, optional
        More keys of the run's table (:class:`tacitarm.RunSpec`).
    progress : callable, optional
        Called with one line after each generation.

    Returns
    -------
    ModelFreeResult
        ``best["torques"]``, shape (n_intervals, n) [N m], and ``best["period_s"]``.
    """
    settings = _checked_settings(settings)
    n_intervals = v.integer("n_intervals", n_intervals, minimum=1)
    cycles = v.integer("cycles", cycles, minimum=1)
    feedback = v.choice("feedback", feedback, FEEDBACK)
    start_kind = v.choice("start", start, STARTS)
    bound = v.real("torque_bound_nm [N m]", torque_bound_nm, positive=True)
    if cycles < settings.last_cycles:
        raise v.ParameterError(
            f"cycles must be at least last_cycles = {settings.last_cycles}, got {cycles}"
        )
    extra = dict(spec or {})
    table = {**extra, "controller": "pd" if feedback == "pd" else "external", "load_kg": load_kg}
    probe = RunSpec.from_dict(table)
    period = 1.0 / float(probe.task["frequency_hz"])
    dt = float(probe.dt_s)
    steps = v.whole_steps(period / n_intervals, dt)
    if steps is None:
        raise v.ParameterError(
            f"n_intervals {n_intervals}: an interval of {period / n_intervals:g} s is not a "
            f"whole number of steps of dt {dt:g} s"
        )
    base = probe.replace(duration_s=cycles * period)
    n = len(base.q0_deg)
    cma = _import_cma()
    start = time.perf_counter()
    lanes = population(n_intervals * n, settings)
    # one interval a call: the calls are short, and numba's threads cost more than they
    # give there (measured: 500 calls of 19 lanes in 2.1 s on 2 threads, 0.38 s on 1)
    sim = Session([base] * lanes, record="cycles", threads=settings.threads or 1)

    def costs(X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        k = X.shape[0]
        if k < lanes:  # the start point and the final re-run: lane 0, the others idle copies
            X = np.concatenate([X, np.repeat(X[:1], lanes - k, axis=0)])
        tau = X.reshape(lanes, n_intervals, n)
        sim.reset()
        for _ in range(cycles):
            for j in range(n_intervals):
                sim.advance(steps, tau[:, j, :])
        res = sim.result()
        ok = [st["status"] == "ok" for st in res.status]
        c, E, e = _costs(res.cycle_columns(), lanes, ok, settings)
        return c[:k], E[:k], e[:k]

    scale, measured = _measured_feedback(base, n_intervals, settings)
    x0 = np.clip(measured.ravel(), -bound, bound) if start_kind == "feedback" else measured * 0.0
    x0 = np.ravel(x0)
    start_cost = float(costs(x0[None, :])[0][0])
    stds = np.tile(scale, n_intervals)
    lo, hi = np.full(x0.size, -bound), np.full(x0.size, bound)
    best_x, best_f, evals, gens, history = _search(
        cma, x0, lambda X: costs(X)[0], settings, bounds=(lo, hi), stds=stds,
        progress=progress, label=f"CMA-ES torque profile {load_kg:g} kg",
    )  # fmt: skip
    if start_cost <= best_f:
        best_x, best_f = x0, start_cost
    cost, energy, error = costs(best_x[None, :])
    return ModelFreeResult(
        kind="torque_profile",
        load_kg=float(load_kg),
        energy_j=float(energy[0]),
        error_rms_m=float(error[0]),
        cost=float(best_f),
        start_cost=start_cost,
        evaluations=evals,
        generations=gens,
        wall_time_s=time.perf_counter() - start,
        best={
            "torques": best_x.reshape(n_intervals, n),
            "period_s": period,
            "n_intervals": n_intervals,
            "feedback": feedback,
            "feedback_scale_nm": scale.tolist(),
        },
        history=history,
        settings=settings,
        spec=base.to_dict(),
        status="ok" if cost[0] < PENALTY else "diverged",
    )


def _measured_feedback(
    base: RunSpec, n_intervals: int, settings: ModelFreeSettings
) -> tuple[np.ndarray, np.ndarray]:
    """The zero-profile run's last cycle: RMS feedback torque per joint [N m] and its means.

    Returns the per-joint scale (at least 0.01 N m; 0.1 N m without feedback)
    and the feedback torque averaged over each interval, shape (n_intervals, n).
    """
    n = len(base.q0_deg)
    if base.controller == "external":
        return np.full(n, 0.1), np.zeros((n_intervals, n))
    res = simulate_batch([base], record="full", threads=settings.threads)
    tau_fb = np.asarray(res.results[0].tau_fb)
    period_steps = round(1.0 / float(base.task["frequency_hz"]) / float(base.dt_s))
    last = tau_fb[-period_steps:]
    if last.shape[0] != period_steps or not np.all(np.isfinite(last)):
        return np.full(n, 0.1), np.zeros((n_intervals, n))
    rms = np.sqrt(np.mean(last**2, axis=0))
    means = last.reshape(n_intervals, period_steps // n_intervals, n).mean(axis=1)
    return np.maximum(rms, 0.01), means
