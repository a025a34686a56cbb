"""Table 1's energies on every engine: native, MuJoCo and the paper's own, ODE.

The paper simulated its arm with the Open Dynamics Engine (through MatODE)
and states none of ODE's settings. This experiment runs Table 1's six 70 s
runs (PD, tacit learning and high-gain PD at 0 and 0.5 kg, the scenarios of
:func:`tacitarm.experiments.table1.table1`, tabulated by its
:func:`~tacitarm.experiments.table1.tabulate`) on

* the native engine and MuJoCo at 1 ms (and native at 5 and 10 ms);
* ODE with both steppers (``dWorldStep``, ``dWorldQuickStep``) at 1, 5 and
  10 ms, at ODE's own defaults (ERP 0.2, CFM 1e-10);
* ODE's world stepper at 1 ms with ERP and CFM each at a loose and a stiff
  setting (:data:`LOOSE`, :data:`STIFF`), and with the segments' inertias
  from capsule geometry of their given masses instead of the given ones
  (:func:`tacitarm.engines.ode.engine.capsule_inertia`);

and sets each last-cycle energy beside the paper's (Table 1, 70 s). The
setting the paper would have had, ODE's world stepper at its defaults and
the paper's 1 ms (:data:`PAPER_SETTING`), answers the claim
``"paper-engine-energies"`` (:mod:`tacitarm.experiments.claims`).

A run that diverged says so (when and why) instead of an energy; a setting
whose step the stability check refuses is marked refused; an engine whose
library is missing is skipped with the reason. All runs go through
:func:`tacitarm.simulate_batch` (one batch per step, over numba threads).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from tacitarm._report import Report
from tacitarm._validation import ParameterError
from tacitarm.engines import engine_class, engine_names, engine_options
from tacitarm.experiments.table1 import Table1, tabulate
from tacitarm.metrics.cycles import CycleMetrics
from tacitarm.paper import (
    CONTROLLER_NAMES,
    PAPER_DURATION,
    PAPER_LOADS,
    paper_arm,
    scenario,
)
from tacitarm.paper import published as paper
from tacitarm.simulation.batch import Run, simulate_batch
from tacitarm.spec import RunSpec

__all__ = [
    "FULL_GRID",
    "LOOSE",
    "PAPER_SETTING",
    "QUICK_GRID",
    "STIFF",
    "EngineSetting",
    "EnginesResult",
    "engines",
    "paper_value",
    "table1_cells",
]

#: ERP and CFM of the loose and the stiff ODE settings. ERP 0.02 corrects a fiftieth
#: of a hinge's drift per step, 0.8 nearly all of it (ODE advises 0.1-0.8); CFM 1e-3
#: lets the hinges give (ODE's "spongy"), 0 makes them rigid.
LOOSE = {"erp": 0.02, "cfm": 1e-3}
STIFF = {"erp": 0.8, "cfm": 0.0}


@dataclass(frozen=True)
class EngineSetting:
    """One way of simulating Table 1's runs: an engine, its options and the step.

    Attributes
    ----------
    label : str
        How tables name it (``"ode world 1 ms"``).
    engine : str
        A registered engine.
    dt : float
        Step [s].
    options : tuple of (str, object)
        The engine's options (``engine_options`` of a run), ``()`` for its defaults.
    """

    label: str
    engine: str
    dt: float = 1e-3
    options: tuple[tuple[str, Any], ...] = ()

    def run_options(self) -> dict[str, Any] | None:
        """The run's ``engine_options``: the options given, ``None`` for the engine's defaults."""
        return dict(self.options) or None

    def describe(self) -> dict[str, Any]:
        """Engine, step [s] and every option of the engine (defaults filled in)."""
        return {
            "engine": self.engine,
            "dt_s": self.dt,
            **engine_options(self.engine, dict(self.options)),
        }


def _ode(label: str, dt: float = 1e-3, **options: Any) -> EngineSetting:
    return EngineSetting(label, "ode", dt, tuple(options.items()))


#: The setting the paper would have had: ODE's world stepper at its defaults, 1 ms.
PAPER_SETTING = "ode world 1 ms"

#: Every setting of the full experiment, in the order of its table.
FULL_GRID: tuple[EngineSetting, ...] = (
    EngineSetting("native 1 ms", "native", 1e-3),
    EngineSetting("native 5 ms", "native", 5e-3),
    EngineSetting("native 10 ms", "native", 1e-2),
    EngineSetting("mujoco 1 ms", "mujoco", 1e-3),
    _ode(PAPER_SETTING),
    _ode("ode world 5 ms", 5e-3),
    _ode("ode world 10 ms", 1e-2),
    _ode("ode quick 1 ms", 1e-3, stepper="quick"),
    _ode("ode quick 5 ms", 5e-3, stepper="quick"),
    _ode("ode quick 10 ms", 1e-2, stepper="quick"),
    _ode("ode world 1 ms, erp loose", erp=LOOSE["erp"]),
    _ode("ode world 1 ms, erp stiff", erp=STIFF["erp"]),
    _ode("ode world 1 ms, cfm loose", cfm=LOOSE["cfm"]),
    _ode("ode world 1 ms, cfm stiff", cfm=STIFF["cfm"]),
    _ode("ode world 1 ms, inertia geometry", inertia="geometry"),
)

#: The reduced grid of ``--quick``: native and the paper's ODE setting at 1 ms, and
#: ODE's quick stepper at 10 ms.
QUICK_GRID: tuple[EngineSetting, ...] = (
    FULL_GRID[0],
    FULL_GRID[4],
    FULL_GRID[9],
)


def table1_cells() -> list[tuple[str, float]]:
    """Table 1's six runs, (controller, load as stated [kg]), in the order of :func:`table1`."""
    return [(ctrl, load) for load in PAPER_LOADS for ctrl in CONTROLLER_NAMES]


def paper_value(ctrl: str, load: float) -> tuple[float, float]:
    """The paper's 70 s (error [m], energy [J]) of one cell of Table 1."""
    ref = paper.TABLE1[load][PAPER_DURATION][ctrl]
    return (ref[0][0], ref[1][0]) if ctrl == "tacit" else (ref[0], ref[1])


def _unavailable(engine: str) -> str | None:
    """Why ``engine`` cannot be built here (its library is missing), or ``None``."""
    if engine not in engine_names():
        return f"engine {engine!r} is not registered"
    try:
        engine_class(engine)(paper_arm(), 1e-3)
    except ParameterError as exc:
        return str(exc)
    return None


@dataclass(frozen=True)
class EnginesResult(Report):
    """Table 1's 70 s energies per engine setting, beside the paper's.

    Attributes
    ----------
    rows : list of dict
        One per (setting, load, controller): ``setting``, ``engine``, ``dt_s``,
        the engine's options (``stepper``, ``erp``, ``cfm``, ``inertia``, ... for
        ODE), ``load_kg``, ``controller``, ``status`` (``"ok"``, ``"diverged"``,
        ``"refused"`` or ``"skipped"``), ``reason``, ``t_stop_s``, ``energy_j``
        and ``error_rms_m`` of the last cycle (``None`` unless ``"ok"``), the
        paper's ``paper_energy_j`` and ``paper_error_rms_m``, and ``energy_ratio``
        (ours / paper's).
    tables : dict
        Setting label -> its whole :class:`~tacitarm.experiments.table1.Table1`
        (settings whose six runs all completed).
    settings : dict
        How the runs were made.
    """

    rows: list[dict[str, Any]]
    tables: dict[str, Table1]
    settings: dict[str, Any]

    def labels(self) -> list[str]:
        """The settings, in the order of the table."""
        return list(dict.fromkeys(r["setting"] for r in self.rows))

    def setting_rows(self, label: str) -> list[dict[str, Any]]:
        """The six rows of one setting (in Table 1's order), or raise naming the labels."""
        out = [r for r in self.rows if r["setting"] == label]
        if not out:
            raise ParameterError(f"setting must be one of {self.labels()}, got {label!r}")
        return out

    def worst_deviation(self, label: str) -> float:
        """Largest ``|ours / paper's - 1|`` of the six energies of ``label`` (inf: one missing)."""
        devs = [
            abs(r["energy_ratio"] - 1.0) if r["status"] == "ok" else math.inf
            for r in self.setting_rows(label)
        ]
        return max(devs)

    def agreement(self, label: str, reference: str = FULL_GRID[0].label) -> float:
        """Largest relative difference of the six energies of ``label`` from ``reference``'s."""
        a, b = self.setting_rows(label), self.setting_rows(reference)
        worst = 0.0
        for x, y in zip(a, b, strict=True):
            if x["status"] != "ok" or y["status"] != "ok":
                return math.inf
            worst = max(worst, abs(x["energy_j"] / y["energy_j"] - 1.0))
        return worst

    def document(self) -> dict[str, Any]:
        """Settings, rows and, per setting, its largest deviation from the paper's energies."""
        return {
            "settings": self.settings,
            "paper_setting": PAPER_SETTING,
            "worst_deviation": {label: self.worst_deviation(label) for label in self.labels()},
            "rows": self.rows,
        }


def _row(
    setting: EngineSetting, ctrl: str, load: float, status: str, reason: str = ""
) -> dict[str, Any]:
    pe, pE = paper_value(ctrl, load)
    # every row names the engine's options with their defaults, also a row skipped for a
    # missing library (the schema needs no library): the claims find the paper's setting by them
    return {
        "setting": setting.label,
        **setting.describe(),
        "load_kg": load,
        "controller": ctrl,
        "status": status,
        "reason": reason,
        "t_stop_s": None,
        "energy_j": None,
        "error_rms_m": None,
        "energy_ratio": None,
        "paper_energy_j": pE,
        "paper_error_rms_m": pe,
    }


def _runs(setting: EngineSetting, com: str) -> list[Run]:
    """Table 1's six 70 s runs (its scenarios, as run descriptions) on ``setting``."""
    out = []
    for ctrl, load in table1_cells():
        sc = scenario(f"{ctrl}-{load:g}kg", com=com)
        table = sc.to_table()
        table["labels"] = {"scenario": sc.name, "setting": setting.label}
        options = setting.run_options()
        if options:
            table["engine_options"] = dict(options)
        spec = RunSpec(table, dt_s=setting.dt, engine=setting.engine)
        out.append(spec.to_run())
    return out


def engines(
    grid: Sequence[EngineSetting] | None = None,
    *,
    quick: bool = False,
    com: str = "de_leva",
    energy: str = "abs_work",
    threads: int | None = None,
    progress: Callable[[str], None] | None = None,
) -> EnginesResult:
    """Run Table 1's six 70 s runs on each engine setting and set them beside the paper's.

    Parameters
    ----------
    grid : sequence of EngineSetting, optional
        The settings (default :data:`FULL_GRID`, or :data:`QUICK_GRID` with ``quick``).
    quick : bool
        The reduced grid (for tests and a first look).
    com : {"de_leva", "mid"}
        Centres of mass of the arm.
    energy : str
        Energy reading (:mod:`tacitarm.metrics.cycles`; Table 1's ``"abs_work"``).
    threads : int, optional
        numba threads of :func:`tacitarm.simulate_batch` (default: all cores).
    progress : callable, optional
        Called with a message before each batch (one per step).

    Returns
    -------
    EnginesResult
    """
    if grid is None:
        grid = QUICK_GRID if quick else FULL_GRID
    grid = list(grid)
    labels = [s.label for s in grid]
    if len(set(labels)) != len(labels) or not grid:
        raise ParameterError(f"grid must hold at least one setting, each label once; got {labels}")
    missing = {e: _unavailable(e) for e in dict.fromkeys(s.engine for s in grid)}
    rows: dict[str, list[dict[str, Any]]] = {}
    metrics: dict[str, dict[tuple[str, float], CycleMetrics]] = {}
    todo: dict[float, list[EngineSetting]] = {}
    for s in grid:
        why = missing[s.engine]
        if why is not None:
            rows[s.label] = [_row(s, c, ld, "skipped", why) for c, ld in table1_cells()]
        else:
            todo.setdefault(float(s.dt), []).append(s)
    for dt, settings in todo.items():
        runs = [run for s in settings for run in _runs(s, com)]
        if progress:
            progress(
                f"engines: {len(runs)} runs of 70 s at dt {1e3 * dt:g} ms "
                f"({', '.join(s.label for s in settings)})"
            )
        try:
            batch = simulate_batch(runs, record="cycles", threads=threads)
        except ParameterError as exc:  # the step check refuses the step for every engine
            for s in settings:
                rows[s.label] = [_row(s, c, ld, "refused", str(exc)) for c, ld in table1_cells()]
            continue
        for k, s in enumerate(settings):
            got, rows[s.label] = {}, []
            for j, (ctrl, load) in enumerate(table1_cells()):
                i = k * len(table1_cells()) + j
                st = batch.status[i]
                row = _row(s, ctrl, load, st["status"], st["reason"])
                row["t_stop_s"] = float(st["t_stop_s"])
                if st["status"] == "ok":
                    m = batch.segment_metrics(i, energy)
                    got[(ctrl, load)] = m
                    row["energy_j"] = float(m.energy[m.at(PAPER_DURATION)])
                    row["error_rms_m"] = float(m.error_rms[m.at(PAPER_DURATION)])
                    row["energy_ratio"] = row["energy_j"] / row["paper_energy_j"]
                rows[s.label].append(row)
            if len(got) == len(table1_cells()):
                metrics[s.label] = got
    tables = {
        s.label: tabulate(
            metrics[s.label],
            {
                "engine": s.engine,
                "integrator": "semi_implicit_euler",
                "dt": s.dt,
                "com": com,
                "energy": energy,
            },
        )
        for s in grid
        if s.label in metrics
    }
    # Table 1's own tabulation gives the 70 s cells of every complete setting
    for label, tab in tables.items():
        by = {
            (r["controller"], r["load_kg"]): r for r in tab.rows if r["time_s"] == PAPER_DURATION
        }
        for row in rows[label]:
            cell = by[(row["controller"], row["load_kg"])]
            row["energy_j"], row["error_rms_m"] = cell["energy_j"], cell["error_rms_m"]
            row["energy_ratio"] = cell["energy_j"] / cell["paper_energy_j"]
    settings_out = {
        "quick": bool(quick),
        "com": com,
        "energy": energy,
        "duration_s": PAPER_DURATION,
        "threads": threads,
        "grid": [s.label for s in grid],
    }
    return EnginesResult([r for s in grid for r in rows[s.label]], tables, settings_out)
