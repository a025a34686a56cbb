"""Reproduce the paper's tables, figures and report into a folder, from a script or the CLI.

Each ``reproduce_*`` function runs one experiment, writes its files into
``out`` and returns what it computed and wrote (:class:`Written`);
:func:`reproduce_all` runs the whole pipeline of ``tacitarm reproduce all``
(Tables 1 and 2, Figs. 3-9, the contrasts, the cerebellar patient, the
claims and the HTML report) and returns a :class:`Reproduction`. Nothing
here prints: progress goes to the ``progress=`` callable, one message per
step, as everywhere in :mod:`tacitarm.experiments` (a
:class:`tacitarm._progress.Progress` draws them as a bar or as lines).

Every file is written under a temporary name beside its final one and
renamed when complete (:mod:`tacitarm._io`).

Examples
--------
>>> from tacitarm.experiments.reproduce import reproduce_all
>>> done = reproduce_all("results", formats=("png",), progress=print)  # doctest: +SKIP
>>> done.report  # doctest: +SKIP
PosixPath('results/report.html')
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tacitarm._io import write_text
from tacitarm._validation import ParameterError
from tacitarm.experiments import cerebellar as cerebellar_experiment
from tacitarm.experiments import claims as claims_module
from tacitarm.experiments import contrasts as contrasts_experiment
from tacitarm.experiments import forcefield as forcefield_experiment
from tacitarm.experiments import report as report_module
from tacitarm.experiments import sensitivity as sensitivity_experiment
from tacitarm.experiments import sensorimotor as sensorimotor_experiment
from tacitarm.experiments import table1 as table1_experiment
from tacitarm.experiments import table2 as table2_experiment
from tacitarm.optimal.periodic import OptimalControlSettings
from tacitarm.optimal.periodic import solver_progress as _solver_progress
from tacitarm.paper import CONTROLLER_NAMES, PAPER_LOADS, scenario_names

try:  # the plots extra: matplotlib
    from tacitarm.experiments import figures
except ImportError as exc:  # pragma: no cover - matplotlib is installed in the test setup
    figures = None  # type: ignore[assignment]
    PLOTS_MISSING: str | None = str(exc)
else:
    PLOTS_MISSING = None

try:  # the figures of the studies beyond the paper: matplotlib too
    from tacitarm.plots import bastian as _bastian_plots
    from tacitarm.plots import contrasts as _contrast_plots
    from tacitarm.plots import forcefield as _forcefield_plots
except ImportError:  # pragma: no cover - their JSON is written without them
    _bastian_plots = _contrast_plots = _forcefield_plots = None  # type: ignore[assignment]

__all__ = [
    "ALL_PARTS",
    "CEREBELLAR_LEVELS",
    "FIGURE_FORMATS",
    "MAX_INTERVALS",
    "MIN_INTERVALS",
    "PLOTS_MISSING",
    "TABLE1_STEPS",
    "TABLE2_STEPS",
    "Reproduction",
    "Written",
    "all_steps",
    "casadi_missing",
    "check_intervals",
    "figures_steps",
    "paper_run_steps",
    "reproduce_all",
    "reproduce_cerebellar",
    "reproduce_contrasts",
    "reproduce_figures",
    "reproduce_forcefield",
    "reproduce_sensitivity",
    "reproduce_sensorimotor",
    "reproduce_table1",
    "reproduce_table2",
    "sensitivity_steps",
]

log = logging.getLogger("tacitarm")

Progress = Callable[[str], Any] | None

#: What :func:`reproduce_all` writes into its folder, in order (``figures`` is a folder).
ALL_PARTS = (
    "table1.csv",
    "table2.json",
    "table2.csv",
    "figures",
    "contrasts.json",
    "cerebellar.json",
    "claims.json",
    "report.html",
)
#: Learning levels (fractions of the paper's C) of the cerebellar patient in the report.
CEREBELLAR_LEVELS = (1.0, 0.5, 0.2, 0.0)
#: Figure formats of Figs. 3-9 (empty where matplotlib is missing).
FIGURE_FORMATS: tuple[str, ...] = () if figures is None else tuple(figures.FIGURE_FORMATS)
#: Progress steps of Table 1: one per run (controllers x loads).
TABLE1_STEPS = len(CONTROLLER_NAMES) * len(PAPER_LOADS)
#: Progress steps of Table 2: a solve and a replay per load.
TABLE2_STEPS = 2 * len(PAPER_LOADS)
#: Fewest collocation intervals of Table 2's optimiser (OptimalControlSettings' own minimum).
MIN_INTERVALS = 10
#: Most collocation intervals of Table 2's optimiser. Measured here (one load from a cold
#: start, abs_work, hard tracking, 2 cores shared with other work): 50 intervals (the
#: paper's) solved in 3.6 s, 200 in 47 s, 300 in 70 s, 500 in 51 s at 0 kg and 285 s at
#: 0.5 kg (215 iterations), all under 200 MB; 1000 had not finished after 15 minutes.
#: Each IPOPT iteration factorises a system of some 9 N variables and the iterations vary
#: (30 to 215 above), while the energy moves by under 0.1 % beyond 50 (12.146 J at 50,
#: 12.154 J at 200, 300 and 500): more intervals buy minutes, not accuracy. Without a
#: bound, 10^5 ran over 5 minutes before its first iteration and 10^9 took 1 GB every 5 s.
MAX_INTERVALS = 500
#: Files of an earlier :func:`reproduce_all` removed before it starts.
_STALE = ("report.html", "claims.json")


@dataclass(frozen=True)
class Written:
    """What one ``reproduce_*`` function computed and wrote.

    Attributes
    ----------
    result : object
        What the experiment returned (a ``Table1``, ``Table2``, ``PaperRuns``,
        ``Contrasts``, ...).
    files : dict of str to Path
        File name -> path of every data file written, in the order written.
    figures : dict of str to list of Path
        Figure name -> its files, one per format; empty where none were drawn.
    """

    result: Any
    files: dict[str, Path] = field(default_factory=dict)
    figures: dict[str, list[Path]] = field(default_factory=dict)

    @property
    def n_figure_files(self) -> int:
        """Figure files written, over every figure and format."""
        return sum(len(p) for p in self.figures.values())


@dataclass(frozen=True)
class Reproduction:
    """What :func:`reproduce_all` wrote and found.

    Attributes
    ----------
    out : Path
        The folder.
    table1, table2
        Table 1 (``Table1``) and Table 2 (``Table2``; ``None`` when left out).
    table2_missing : str or None
        Why Table 2 was left out (``None`` when it was computed).
    figures : dict of str to list of Path
        Figs. 3-9: name -> files, one per format (png always).
    contrasts, cerebellar
        The ``Contrasts`` and the ``CerebellarResult`` the claims and the report use.
    claims : list of Claim
        Every claim checked, in the report's order.
    unchecked : list of Unchecked
        The claims left unchecked, with the reason.
    report : Path
        The HTML report.
    files : dict of str to Path
        Name (of :data:`ALL_PARTS`) -> path of everything written, in order.
    """

    out: Path
    table1: Any
    table2: Any | None
    table2_missing: str | None
    figures: dict[str, list[Path]]
    contrasts: Any
    cerebellar: Any
    claims: list[Any]
    unchecked: list[Any]
    report: Path
    files: dict[str, Path]

    def summary(self) -> str:
        """One line: how many claims were reproduced, partly reproduced and not."""
        return claims_module.summary(self.claims)


# --- what is there, and how long it takes ------------------------------------------------------
def casadi_missing() -> str | None:
    """Why Table 2 cannot be computed here: casadi's import error, or ``None`` if it can.

    Returns
    -------
    str or None
        The message of the ``ImportError`` of ``import casadi``; ``None`` when
        casadi is installed.
    """
    try:
        import casadi  # noqa: F401
    except ImportError as exc:
        return str(exc)
    return None


def check_intervals(optimal: OptimalControlSettings) -> OptimalControlSettings:
    """Refuse Table 2's optimiser settings whose intervals are beyond :data:`MAX_INTERVALS`.

    Parameters
    ----------
    optimal : OptimalControlSettings
        The settings to check.

    Returns
    -------
    OptimalControlSettings
        ``optimal``.

    Raises
    ------
    ParameterError
        Naming ``n_intervals``, its value and the allowed range.
    """
    if not isinstance(optimal, OptimalControlSettings):
        raise ParameterError(
            f"optimal must be an OptimalControlSettings, got {type(optimal).__name__}"
        )
    if optimal.n_intervals > MAX_INTERVALS:
        raise ParameterError(
            f"n_intervals {optimal.n_intervals}: Table 2's optimiser takes {MIN_INTERVALS} to "
            f"{MAX_INTERVALS} collocation intervals per cycle (the paper: 50; beyond "
            f"{MAX_INTERVALS} a solve takes many minutes and no more accuracy)"
        )
    return optimal


def _require_figures() -> Any:
    if figures is None:
        raise ParameterError(
            f"figures need matplotlib ({PLOTS_MISSING}); install it with pip install "
            "'tacitarm[plots]'"
        )
    return figures


def paper_run_steps() -> int:
    """Progress steps of :func:`tacitarm.experiments.figures.run_paper`: one per run.

    Returns
    -------
    int
        The runs of Table 1 and the tacit runs in the other directions.
    """
    directions = [n for n in scenario_names() if n.startswith("tacit-direction")]
    return TABLE1_STEPS + len(directions)


def figures_steps() -> int:
    """Progress steps of :func:`reproduce_figures`: the runs, then one per figure."""
    return paper_run_steps() + len(_require_figures().FIGURES)


def all_steps(table2: bool | None = None) -> int:
    """Progress steps of :func:`reproduce_all`.

    Parameters
    ----------
    table2 : bool, optional
        Whether Table 2 is computed (default: when casadi is installed).

    Returns
    -------
    int
        The runs and figures, Table 2's steps, the contrasts, the cerebellar
        patient, and the claims with the report.
    """
    if table2 is None:
        table2 = casadi_missing() is None
    return figures_steps() + (TABLE2_STEPS if table2 else 0) + 3


def sensitivity_steps(samples: int | None, method: str = "sobol", per_joint: bool = False) -> int:
    """Progress steps of :func:`tacitarm.experiments.sensitivity.sensitivity`: one per chunk.

    Parameters
    ----------
    samples : int, optional
        Base samples (Sobol) or trajectories (Morris); default: the method's
        :data:`~tacitarm.experiments.sensitivity.DEFAULT_SAMPLES`.
    method : {"sobol", "morris"}
        The sampling method.
    per_joint : bool
        One damping and one armature per joint.

    Returns
    -------
    int
        Chunks of settings the analysis runs (``N (D + 2)`` settings for
        Sobol, ``N (D + 1)`` for Morris, with ``D`` parameters).
    """
    sens = sensitivity_experiment
    n = sens.DEFAULT_SAMPLES[method] if samples is None else samples
    d = len(sens.parameter_space(per_joint))
    settings = n * (d + 2 if method == "sobol" else d + 1)
    # the chunk size is private to sensitivity.py (it should export it)
    return math.ceil(settings / sens.CHUNK_SAMPLES)


# --- helpers -------------------------------------------------------------------------------------
def _folder(out: str | os.PathLike[str]) -> Path:
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise ParameterError(f"out {str(path)!r} is an existing file; it must be a folder")
    return path


def _formats(formats: str | Sequence[str], *, need_png: bool = False) -> tuple[str, ...]:
    allowed = _require_figures().FIGURE_FORMATS
    items = (formats,) if isinstance(formats, str) else tuple(formats)
    items = tuple(dict.fromkeys(items))
    bad = [x for x in items if x not in allowed]
    if bad or not items:
        raise ParameterError(f"formats must each be one of {list(allowed)}, got {bad or 'none'}")
    if need_png and "png" not in items:
        items = ("png", *items)
    return items


def _sim(engine: str, integrator: str, dt: float) -> dict[str, Any]:
    return {"engine": engine, "integrator": integrator, "dt": dt}


def _save(
    result: Any,
    out: Path,
    name: str,
    *,
    csv: bool = False,
    figures_of: Callable[[Any, Path], Any] | None = None,
) -> Written:
    """Write ``out/NAME.json`` (and ``.csv``) and, where matplotlib is there, the figures."""
    out.mkdir(parents=True, exist_ok=True)
    files = {f"{name}.json": write_text(out / f"{name}.json", result.to_json())}
    if csv:
        files[f"{name}.csv"] = write_text(out / f"{name}.csv", result.to_csv())
    made: Any = figures_of(result, out) if figures_of is not None else {}
    drawn = made if isinstance(made, dict) else {name: list(made)}
    return Written(result, files, {k: list(v) for k, v in drawn.items() if v})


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
    return Written(tab, {"table1.csv": write_text(path / "table1.csv", tab.to_csv())})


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
        "table2.json": write_text(path / "table2.json", tab.to_json()),
        "table2.csv": write_text(path / "table2.csv", tab.to_csv()),
    }
    return Written(tab, files)


def reproduce_figures(
    out: str | os.PathLike[str],
    *,
    formats: str | Sequence[str] = ("png", "pdf"),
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
    runs = fig.run_paper(com=com, energy=energy, progress=progress, **_sim(engine, integrator, dt))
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
        there, ``contrasts.png`` and ``.pdf``.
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


# --- everything ----------------------------------------------------------------------------------
def reproduce_all(
    out: str | os.PathLike[str],
    *,
    formats: str | Sequence[str] = ("png", "pdf"),
    engine: str = "native",
    integrator: str = "semi_implicit_euler",
    dt: float = 1e-3,
    com: str = "de_leva",
    energy: str = "abs_work",
    optimal: OptimalControlSettings | None = None,
    table2: bool | None = None,
    progress: Progress = None,
    solver_progress: Progress = None,
) -> Reproduction:
    """Tables 1 and 2, Figs. 3-9, the contrasts, the cerebellar patient, claims and report.

    What ``tacitarm reproduce all`` runs: the nine 70 s runs (Table 1 is
    tabulated from them, so they run once), Table 2 where casadi is
    installed, the figures, the contrasts of PD, tacit learning and
    feedback-error learning, the cerebellar patient at
    :data:`CEREBELLAR_LEVELS`, the check of every claim, and the HTML report
    with the PNG figures embedded. A report and claims left from an earlier
    run are removed first, so a failed run leaves none.

    Parameters
    ----------
    out : str or path-like
        The folder, created when missing (the figures go to its ``figures``).
    formats : str or sequence of str
        Figure formats, of :data:`FIGURE_FORMATS`; png is always written, for the report.
    engine, integrator : str
        Physics engine and integrator of every run (see :func:`tacitarm.simulate`).
    dt : float
        Step [s] of every run, a whole number of steps per reaching cycle.
    com : {"de_leva", "mid"}
        Centres of mass of the arm.
    energy : str
        Energy reading of the metrics (see :mod:`tacitarm.metrics.cycles`).
    optimal : OptimalControlSettings, optional
        Table 2's optimiser settings (default: the paper's 50 intervals, abs_work, hard).
    table2 : bool, optional
        Whether to compute Table 2 (default: when casadi is installed; without
        it the claims that need it are listed as unchecked).
    progress : callable, optional
        Called with a message before each step (:func:`all_steps` in all).
    solver_progress : callable, optional
        Called with a line on the optimiser's state during Table 2's solves
        (see :func:`reproduce_table2`).

    Returns
    -------
    Reproduction
        The tables, figures, claims and the paths of everything written.

    Raises
    ------
    ParameterError
        For an ``out`` that is a file, a format not in :data:`FIGURE_FORMATS`
        or no matplotlib, before any run starts.
    BaseException
        Whatever stopped the pipeline (an error, ``KeyboardInterrupt``), with
        a note naming the files not written.
    """
    path = _folder(out)
    fig = _require_figures()
    formats = _formats(formats, need_png=True)
    optimal = check_intervals(OptimalControlSettings() if optimal is None else optimal)
    missing_casadi = casadi_missing()
    if table2 is None:
        table2 = missing_casadi is None
    if table2:
        why_not = None
    elif missing_casadi is not None:
        why_not = f"needs casadi ({missing_casadi})"
    else:
        why_not = "left out (table2=False)"
    table2_missing = (
        f"Not computed: casadi is not installed ({missing_casadi})."
        if missing_casadi is not None
        else "Not computed: left out of this run."
    )
    sim = _sim(engine, integrator, dt)
    settings = {
        **sim,
        "com": com,
        "energy": energy,
        "table2 intervals": optimal.n_intervals,
        "table2 cost": optimal.cost,
        "table2 tracking": optimal.tracking,
    }
    expected = [p for p in ALL_PARTS if table2 or not p.startswith("table2")]
    path.mkdir(parents=True, exist_ok=True)
    for stale in _STALE:  # a report from an earlier run must not outlive a failed one
        (path / stale).unlink(missing_ok=True)
    files: dict[str, Path] = {}
    try:
        runs = fig.run_paper(com=com, energy=energy, progress=progress, **sim)
        tab1 = table1_experiment.tabulate(runs.metrics, settings)
        files["table1.csv"] = write_text(path / "table1.csv", tab1.to_csv())
        tab2 = None
        if table2:
            with _solver_progress(solver_progress):
                tab2 = table2_experiment.table2(
                    optimal, com=com, energy=energy, progress=progress, **sim
                )
            files["table2.json"] = write_text(path / "table2.json", tab2.to_json())
            files["table2.csv"] = write_text(path / "table2.csv", tab2.to_csv())
        elif missing_casadi is not None:
            log.warning("casadi is not installed: Table 2 is left out of the report")
        figure_paths = fig.make_figures(runs, path / "figures", formats=formats, progress=progress)
        files["figures"] = path / "figures"
        if progress:
            progress("contrasts: PD, tacit learning and feedback-error learning")
        con = contrasts_experiment.contrasts(com=com, energy=energy, **sim)
        files["contrasts.json"] = write_text(path / "contrasts.json", con.to_json())
        if progress:
            progress("the cerebellar patient")
        cb = cerebellar_experiment.cerebellar(levels=CEREBELLAR_LEVELS, com=com, **sim)
        files["cerebellar.json"] = write_text(path / "cerebellar.json", cb.to_json())
        if progress:
            progress("claims and report")
        claims = claims_module.check_claims(runs, tab2, contrasts=con, cerebellar=cb)
        unchecked = claims_module.unchecked_claims(tab2, why_not, contrasts=con, cerebellar=cb)
        files["claims.json"] = write_text(
            path / "claims.json", claims_module.claims_to_json(claims)
        )
        report = report_module.write_report(
            path / "report.html",
            table1=tab1,
            table2=tab2,
            figures=figure_paths,
            claims=claims,
            settings=settings,
            notes=report_module.figure_notes(runs, claims),
            unchecked=unchecked,
            table2_missing=table2_missing,
            contrasts=con,
            cerebellar=cb,
        )
        files["report.html"] = report
    except BaseException as exc:
        left = [p for p in expected if p not in files]
        exc.add_note(f"no report was written; missing: {', '.join(left)} (in {path})")
        raise
    return Reproduction(
        out=path,
        table1=tab1,
        table2=tab2,
        table2_missing=None if tab2 is not None else table2_missing,
        figures={k: list(v) for k, v in figure_paths.items()},
        contrasts=con,
        cerebellar=cb,
        claims=list(claims),
        unchecked=list(unchecked),
        report=report,
        files=files,
    )
