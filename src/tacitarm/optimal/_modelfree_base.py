"""What the model-free searches share: settings, results, CMA-ES and the cost of a batch.

See :mod:`tacitarm.optimal.modelfree` for the searches themselves.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tacitarm import _validation as v
from tacitarm.simulation.batch import simulate_batch
from tacitarm.spec.runspec import RunSpec

#: Cost of a run that diverged, was refused or completed too few cycles [J].
PENALTY = 1e6

#: The gains :func:`optimise_gains` may search, with their bounds (searched in log10).
GAIN_BOUNDS: dict[str, tuple[float, float]] = {
    "k": (1.0, 200.0),  # [N/m]
    "A": (1e-3, 1.0),  # wrist stiffness [N m/rad]
    "B": (1e-4, 0.1),  # [N m s/rad]
    "C": (1e-3, 3.0),  # [1/s]
}
GAIN_PARAMETERS = tuple(GAIN_BOUNDS)
_GAIN_UNITS = {"k": "N/m", "A": "N m/rad", "B": "N m s/rad", "C": "1/s"}
FEEDBACK = ("pd", "none")
STARTS = ("feedback", "zero")


def cma_missing() -> str | None:
    """Why ``cma`` cannot be imported, or ``None`` when it can."""
    try:
        import cma  # noqa: F401
    except ImportError as exc:  # pragma: no cover - depends on the environment
        return str(exc)
    return None


def _import_cma():
    try:
        import cma
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise v.ParameterError(
            f"the model-free baselines need cma ({exc}); install it with "
            "pip install 'tacitarm[modelfree]'"
        ) from None
    return cma


@dataclass(frozen=True)
class ModelFreeSettings:
    """How CMA-ES searches and what it minimises.

    Parameters
    ----------
    budget : int
        Plant evaluations (simulated runs) at most, >= 2. Only whole
        generations run: the evaluations spent are the largest multiple of
        the population that fits (CMA-ES may also stop earlier, converged).
    seed : int
        Seed of CMA-ES, >= 0 (handed to ``cma`` as ``seed + 1``: ``cma``
        reads 0 as "from the clock").
    popsize : int or None
        Candidates per generation, >= 2 (default: ``cma``'s ``4 + 3 ln d``
        for ``d`` parameters), at most ``budget``.
    sigma0 : float
        Initial step: decades for the gains; a multiple of the per-joint
        scale for the torque profile (see :func:`optimise_torque_profile`), > 0.
    error_weight : float
        ``w`` of the cost [J/m], >= 0.
    last_cycles : int
        Cycles at the end of each run that the cost averages, >= 1.
    threads : int or None
        numba threads of the batches (default: numba's setting).
    """

    budget: int = 400
    seed: int = 1
    popsize: int | None = None
    sigma0: float = 0.3
    error_weight: float = 1000.0
    last_cycles: int = 5
    threads: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "budget", v.integer("budget", self.budget, minimum=2))
        object.__setattr__(self, "seed", v.integer("seed", self.seed, minimum=0))
        if self.popsize is not None:
            pop = v.integer("popsize", self.popsize, minimum=2)
            if pop > self.budget:
                raise v.ParameterError(
                    f"popsize must be at most the budget ({self.budget}), got {pop}"
                )
            object.__setattr__(self, "popsize", pop)
        object.__setattr__(self, "sigma0", v.real("sigma0", self.sigma0, positive=True))
        object.__setattr__(
            self,
            "error_weight",
            v.real("error_weight [J/m]", self.error_weight, nonnegative=True),
        )
        object.__setattr__(
            self, "last_cycles", v.integer("last_cycles", self.last_cycles, minimum=1)
        )
        if self.threads is not None:
            object.__setattr__(self, "threads", v.integer("threads", self.threads, minimum=1))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ModelFreeSettings:
        """Settings from a mapping; an unknown key raises, naming it."""
        if isinstance(data, Mapping):
            v.unknown_keys("settings", data, tuple(cls.__dataclass_fields__))
        return v.from_mapping(cls, data)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready values."""
        return v.to_mapping(self)


@dataclass(frozen=True, eq=False)
class ModelFreeResult:
    """What a model-free search found, measured on the plant.

    Attributes
    ----------
    kind : str
        ``"gains"`` or ``"torque_profile"``.
    load_kg : float
        Hand load as the paper states it [kg].
    energy_j : float
        Energy of the best parameters' run in its last cycle [J].
    error_rms_m : float
        RMS endpoint error of that cycle [m].
    cost : float
        The best cost found (module docstring) [J].
    start_cost : float
        The cost at the start point [J].
    evaluations : int
        Plant evaluations spent (the start point's and the final re-run not counted).
    generations : int
    wall_time_s : float
        Wall time of the search, start point and final re-run included [s].
    best : dict
        The best parameters in physical units: the gains (``k`` [N/m], ``A``,
        ``B``, ``C`` as in a run's ``gains`` table) or ``torques`` [N m],
        shape (n_intervals, n).
    history : ndarray
        Best cost so far after each generation [J].
    settings : ModelFreeSettings
    spec : dict
        The run the candidates share (a :class:`tacitarm.RunSpec` table).
    status : str
        ``"ok"``, or why the best run is not healthy.
    """

    kind: str
    load_kg: float
    energy_j: float
    error_rms_m: float
    cost: float
    start_cost: float
    evaluations: int
    generations: int
    wall_time_s: float
    best: dict[str, Any]
    history: np.ndarray
    settings: ModelFreeSettings
    spec: dict[str, Any] = field(default_factory=dict)
    status: str = "ok"

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready values (the torque table as nested lists)."""
        best = {
            k: (np.asarray(x).tolist() if isinstance(x, np.ndarray) else x)
            for k, x in self.best.items()
        }
        return {
            "kind": self.kind,
            "load_kg": self.load_kg,
            "energy_j": self.energy_j,
            "error_rms_m": self.error_rms_m,
            "cost_j": self.cost,
            "start_cost_j": self.start_cost,
            "evaluations": self.evaluations,
            "generations": self.generations,
            "wall_time_s": self.wall_time_s,
            "best": best,
            "history_j": np.asarray(self.history).tolist(),
            "settings": self.settings.to_dict(),
            "status": self.status,
        }


# --- the cost ---------------------------------------------------------------------------------


def _costs(
    columns: Mapping[str, np.ndarray], n_runs: int, ok: Sequence[bool], settings: ModelFreeSettings
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per run: cost [J], last-cycle energy [J] and error [m] (NaN where unusable)."""
    m, w = settings.last_cycles, settings.error_weight
    cost = np.full(n_runs, PENALTY)
    energy = np.full(n_runs, np.nan)
    error = np.full(n_runs, np.nan)
    if not columns:
        return cost, energy, error
    run = np.asarray(columns["run"])
    E = np.asarray(columns["energy_j"], dtype=float)
    e = np.asarray(columns["error_rms_m"], dtype=float)
    for i in range(n_runs):
        sel = np.flatnonzero(run == i)
        if not ok[i] or sel.size < m:
            continue
        last = sel[-m:]
        c = float(np.mean(E[last]) + w * np.mean(e[last]))
        if math.isfinite(c):
            cost[i] = min(c, PENALTY)
            energy[i], error[i] = float(E[sel[-1]]), float(e[sel[-1]])
    return cost, energy, error


def _refused_index(exc: v.ParameterError) -> int | None:
    """The run a batch's step check refused (``runs[i]: ...``), or ``None``."""
    found = re.match(r"runs\[(\d+)\]", str(exc))
    return int(found.group(1)) if found else None


def _batch_costs(
    specs: Sequence[RunSpec], settings: ModelFreeSettings
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run ``specs`` as one batch (the step check's refusals cost :data:`PENALTY`)."""
    live = list(range(len(specs)))
    cost = np.full(len(specs), PENALTY)
    energy = np.full(len(specs), np.nan)
    error = np.full(len(specs), np.nan)
    while live:
        try:
            res = simulate_batch(
                [specs[i] for i in live], record="cycles", threads=settings.threads
            )
        except v.ParameterError as exc:
            j = _refused_index(exc)
            if j is None or j >= len(live):
                raise
            del live[j]
            continue
        ok = [s["status"] == "ok" for s in res.status]
        c, E, e = _costs(res.cycle_columns(), len(live), ok, settings)
        cost[live], energy[live], error[live] = c, E, e
        break
    return cost, energy, error


def _search(
    cma: Any,
    x0: np.ndarray,
    evaluate: Callable[[np.ndarray], np.ndarray],
    settings: ModelFreeSettings,
    *,
    bounds: tuple[Any, Any] | None,
    stds: np.ndarray | None,
    progress: Callable[[str], Any] | None,
    label: str,
) -> tuple[np.ndarray, float, int, int, np.ndarray]:
    """Plain ask-and-tell CMA-ES; the best evaluated point, its cost, evals, generations."""
    opts: dict[str, Any] = {
        "seed": settings.seed + 1,
        "verbose": -9,
        "verb_disp": 0,
        "verb_log": 0,
        "maxfevals": settings.budget,
        "tolfun": 1e-9,
        "tolx": 1e-12,
    }
    opts["popsize"] = population(x0.size, settings)
    if bounds is not None:
        opts["bounds"] = [list(bounds[0]), list(bounds[1])]
    if stds is not None:
        opts["CMA_stds"] = list(stds)
    es = cma.CMAEvolutionStrategy(list(x0), settings.sigma0, opts)
    best_x, best_f = x0.copy(), math.inf
    evals, gens, history = 0, 0, []
    while evals + es.popsize <= settings.budget and not es.stop():
        X = es.ask()
        f = np.asarray(evaluate(np.asarray(X, dtype=float)), dtype=float)
        evals += len(X)
        gens += 1
        i = int(np.argmin(f))
        if f[i] < best_f:
            best_f, best_x = float(f[i]), np.array(X[i], dtype=float)
        history.append(best_f)
        es.tell(X, list(f))
        if progress is not None:
            progress(f"{label}: {evals}/{settings.budget} evaluations, best cost {best_f:.4g} J")
    return best_x, best_f, evals, gens, np.asarray(history)


def population(n_parameters: int, settings: ModelFreeSettings) -> int:
    """Candidates per generation: ``popsize``, or ``cma``'s ``4 + 3 ln d``, at most the budget."""
    if settings.popsize is not None:
        return settings.popsize
    return max(2, min(4 + int(3 * math.log(n_parameters)), settings.budget))


def _checked_settings(settings: ModelFreeSettings | Mapping[str, Any] | None) -> ModelFreeSettings:
    if settings is None:
        return ModelFreeSettings()
    if isinstance(settings, Mapping):
        return ModelFreeSettings.from_dict(settings)
    if not isinstance(settings, ModelFreeSettings):
        raise v.ParameterError(
            f"settings must be a ModelFreeSettings or a mapping, got {type(settings).__name__}"
        )
    return settings


# --- gains ------------------------------------------------------------------------------------
