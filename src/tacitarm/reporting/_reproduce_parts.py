"""One experiment each: Tables 1 and 2, Figs. 3-9, and the studies beyond the paper.

Part of :mod:`tacitarm.reporting.reproduce` (which re-exports every
``reproduce_*`` function here): each runs one experiment, writes its files
into ``out`` and returns what it computed and wrote
(:class:`~tacitarm.reporting.reproduce.Written`).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tacitarm._io import write_text
from tacitarm.experiments import cerebellar as cerebellar_experiment
from tacitarm.experiments import contrasts as contrasts_experiment
from tacitarm.experiments import forcefield as forcefield_experiment
from tacitarm.experiments import paper_runs
from tacitarm.experiments import sensitivity as sensitivity_experiment
from tacitarm.experiments import sensorimotor as sensorimotor_experiment
from tacitarm.experiments import table1 as table1_experiment
from tacitarm.experiments import table2 as table2_experiment
from tacitarm.optimal.periodic import OptimalControlSettings
from tacitarm.optimal.periodic import solver_progress as _solver_progress
from tacitarm.reporting._reproduce_base import (
    Progress,
    Written,
    _bastian_plots,
    _contrast_plots,
    _folder,
    _forcefield_plots,
    _formats,
    _require_figures,
    _save,
    _sim,
    check_intervals,
)
from tacitarm.reporting.text import to_csv, to_json


# --- one experiment each -------------------------------------------------------------------------
def reproduce_table1(
    out: str | os.PathLike[str],
    *,
    engine: str = "native",
    integrator: str = "semi_implicit_euler",
    dt: float = 1e-3,
    com: str = "de_leva",
    energy: str = "abs_work",
    progress: Progress = None,
) -> Written:
    """Table 1 (six 70 s runs) into ``out/table1.csv``.

    Parameters
    ----------
    out : str or path-like
        The folder, created when missing.
    engine, integrator : str
        Physics engine and integrator (see :func:`tacitarm.simulate`).
    dt : float
        Step [s], a whole number of steps per reaching cycle.
    com : {"de_leva", "mid"}
        Centres of mass of the arm.
    energy : str
        Energy reading (see :mod:`tacitarm.metrics.cycles`).
    progress : callable, optional
        Called with a message before each run (:data:`TABLE1_STEPS` in all).

    Returns
    -------
    Written
        ``result`` the ``Table1``; ``files["table1.csv"]``.
    """
    path = _folder(out)
    tab = table1_experiment.table1(
        com=com, energy=energy, progress=progress, **_sim(engine, integrator, dt)
    )
    path.mkdir(parents=True, exist_ok=True)
    return Written(tab, {"table1.csv": write_text(path / "table1.csv", to_csv(tab))})


def reproduce_table2(
    out: str | os.PathLike[str],
    optimal: OptimalControlSettings | None = None,
    *,
    engine: str = "native",
    integrator: str = "semi_implicit_euler",
    dt: float = 1e-3,
    com: str = "de_leva",
    energy: str = "abs_work",
    progress: Progress = None,
    solver_progress: Progress = None,
) -> Written:
    """Table 2 (model-based optimal control; needs casadi) into ``table2.json`` and ``.csv``.

    Parameters
    ----------
    out : str or path-like
        The folder, created when missing.
    optimal : OptimalControlSettings, optional
        The optimiser's settings (collocation intervals, cost, tracking).
    engine, integrator, dt, com, energy
        As for :func:`reproduce_table1`; dt in [s].
    progress : callable, optional
        Called with a message before each step (:data:`TABLE2_STEPS` in all).
    solver_progress : callable, optional
        Called with a line on the optimiser's state during each solve (the
        problem built, IPOPT started, each IPOPT iteration; see
        :func:`tacitarm.optimal.periodic.solver_progress`), as
        :meth:`tacitarm._progress.Progress.note` shows it.

    Returns
    -------
    Written
        ``result`` the ``Table2``; ``files["table2.json"]`` and ``files["table2.csv"]``.

    Raises
    ------
    ParameterError
        For more than :data:`MAX_INTERVALS` intervals, before any work.
    """
    path = _folder(out)
    optimal = check_intervals(OptimalControlSettings() if optimal is None else optimal)
    with _solver_progress(solver_progress):
        tab = table2_experiment.table2(
            optimal, com=com, energy=energy, progress=progress, **_sim(engine, integrator, dt)
        )
    path.mkdir(parents=True, exist_ok=True)
    files = {
        "table2.json": write_text(path / "table2.json", to_json(tab)),
        "table2.csv": write_text(path / "table2.csv", to_csv(tab)),
    }
    return Written(tab, files)


def reproduce_figures(
    out: str | os.PathLike[str],
    *,
    formats: str | Sequence[str] = ("png",),
    engine: str = "native",
    integrator: str = "semi_implicit_euler",
    dt: float = 1e-3,
    com: str = "de_leva",
    energy: str = "abs_work",
    progress: Progress = None,
) -> Written:
    """Figs. 3-9 from the nine 70 s runs into ``out/figures/`` (needs matplotlib).

    Parameters
    ----------
    out : str or path-like
        The folder; the figures go to its ``figures`` folder.
    formats : str or sequence of str
        Any of :data:`FIGURE_FORMATS`.
    engine, integrator, dt, com, energy
        As for :func:`reproduce_table1`; dt in [s].
    progress : callable, optional
        Called with a message before each run and each figure
        (:func:`figures_steps` in all).

    Returns
    -------
    Written
        ``result`` the ``PaperRuns``; ``figures`` name -> files.
    """
    path = _folder(out)
    fig = _require_figures()
    formats = _formats(formats)
    runs = paper_runs.run_paper(
        com=com, energy=energy, progress=progress, **_sim(engine, integrator, dt)
    )
    paths = fig.make_figures(runs, path / "figures", formats=formats, progress=progress)
    return Written(runs, {}, {k: list(v) for k, v in paths.items()})


def reproduce_sensitivity(out: str | os.PathLike[str], **options: Any) -> Written:
    """The global sensitivity of Table 1 into ``sensitivity.json`` and ``sensitivity.csv``.

    Parameters
    ----------
    out : str or path-like
        The folder, created before the analysis starts.
    **options
        Passed to :func:`tacitarm.experiments.sensitivity.sensitivity`
        (``samples``, ``method``, ``seed``, ``threads``, ``progress``,
        ``times`` [s], ``duration`` [s], ``per_joint``).

    Returns
    -------
    Written
        ``result`` the ``SensitivityResult``; its two files.
    """
    path = _folder(out)
    path.mkdir(parents=True, exist_ok=True)
    result = sensitivity_experiment.sensitivity(**options)
    return _save(result, path, "sensitivity", csv=True)


def _contrast_figures(result: Any, out: Path) -> Any:
    return [] if _contrast_plots is None else _contrast_plots.make_contrast_figures(result, out)


def _cerebellar_figures(result: Any, out: Path) -> Any:
    return {} if _bastian_plots is None else _bastian_plots.make_cerebellar_figures(result, out)


def _forcefield_figures(result: Any, out: Path) -> Any:
    if _forcefield_plots is None:
        return {}
    return _forcefield_plots.make_forcefield_figures(result, out)


def reproduce_contrasts(out: str | os.PathLike[str], **options: Any) -> Written:
    """PD, tacit learning and feedback-error learning into ``contrasts.json`` and figures.

    Parameters
    ----------
    out : str or path-like
        The folder, created when missing.
    **options
        Passed to :func:`tacitarm.experiments.contrasts.contrasts` (``duration``
        [s], ``engine``, ``integrator``, ``dt`` [s], ``com``, ``energy``, ``progress``, ...).

    Returns
    -------
    Written
        ``result`` the ``Contrasts``; its JSON and, where matplotlib is
        there, ``contrasts.png``.
    """
    path = _folder(out)
    result = contrasts_experiment.contrasts(**options)
    return _save(result, path, "contrasts", figures_of=_contrast_figures)


def reproduce_cerebellar(out: str | os.PathLike[str], **options: Any) -> Written:
    """The cerebellar patient (C scaled 1 -> 0) into ``cerebellar.json`` and figures.

    Parameters
    ----------
    out : str or path-like
        The folder, created when missing.
    **options
        Passed to :func:`tacitarm.experiments.cerebellar.cerebellar` (``levels``,
        ``duration`` [s], ``load`` [kg], ``engine``, ``integrator``, ``dt`` [s],
        ``com``, ``progress``).

    Returns
    -------
    Written
        ``result`` the ``CerebellarResult``; its JSON and, where matplotlib
        is there, its figures.
    """
    path = _folder(out)
    result = cerebellar_experiment.cerebellar(**options)
    return _save(result, path, "cerebellar", figures_of=_cerebellar_figures)


def reproduce_sensorimotor(out: str | os.PathLike[str], **options: Any) -> Written:
    """Tacit learning under sensory delay and motor noise into ``sensorimotor.json``.

    Parameters
    ----------
    out : str or path-like
        The folder, created when missing.
    **options
        Passed to :func:`tacitarm.experiments.sensorimotor.sensorimotor`
        (``seeds``, ``load_kg`` [kg], ``duration`` [s], ``progress``, ...).

    Returns
    -------
    Written
        ``result`` the ``SensorimotorResult``; its JSON.
    """
    path = _folder(out)
    result = sensorimotor_experiment.sensorimotor(**options)
    return _save(result, path, "sensorimotor")


def reproduce_forcefield(out: str | os.PathLike[str], **options: Any) -> Written:
    """Force-field adaptation (curl field, catch trials, washout) into ``forcefield.json``.

    Parameters
    ----------
    out : str or path-like
        The folder, created before the trials start.
    **options
        Passed to :func:`tacitarm.experiments.forcefield.forcefield`
        (``controllers``, ``load_kg`` [kg], ``b`` [N s/m], ``baseline``,
        ``learning``, ``washout``, ``catch_every``, ``seed``, ``engine``, ``progress``).

    Returns
    -------
    Written
        ``result`` the ``ForceFieldResult``; its JSON and, where matplotlib
        is there, its figures.
    """
    path = _folder(out)
    path.mkdir(parents=True, exist_ok=True)
    result = forcefield_experiment.forcefield(**options)
    return _save(result, path, "forcefield", figures_of=_forcefield_figures)
