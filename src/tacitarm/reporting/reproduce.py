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
>>> from tacitarm.reporting.reproduce import reproduce_all
>>> done = reproduce_all("results", formats=("png",), progress=print)  # doctest: +SKIP
>>> done.report  # doctest: +SKIP
PosixPath('results/report.html')
"""

from __future__ import annotations

import logging
import math
import os
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from tacitarm._cache import cache_dir
from tacitarm._io import write_text
from tacitarm._validation import choice
from tacitarm.experiments import cerebellar as cerebellar_experiment
from tacitarm.experiments import claims as claims_module
from tacitarm.experiments import contrasts as contrasts_experiment
from tacitarm.experiments import engines as engines_experiment
from tacitarm.experiments import paper_runs
from tacitarm.experiments import sensitivity as sensitivity_experiment
from tacitarm.experiments import table1 as table1_experiment
from tacitarm.experiments import table2 as table2_experiment
from tacitarm.optimal.casadi_dynamics import casadi_missing
from tacitarm.optimal.periodic import OptimalControlSettings, shared_solutions
from tacitarm.optimal.periodic import solver_progress as _solver_progress
from tacitarm.paper import scenario_names
from tacitarm.reporting import paper as report_module
from tacitarm.reporting._figure_worker import FigureProcess
from tacitarm.reporting._reproduce_base import (
    _STALE,
    ALL_PARTS,
    CEREBELLAR_LEVELS,
    FIGURE_FORMATS,
    MAX_INTERVALS,
    MIN_INTERVALS,
    PLOTS_MISSING,
    TABLE1_STEPS,
    TABLE2_STEPS,
    Progress,
    Reproduction,
    Written,
    _folder,
    _formats,
    _require_figures,
    _sim,
    check_intervals,
)
from tacitarm.reporting._reproduce_base import figures as figures
from tacitarm.reporting._reproduce_parts import (
    reproduce_cerebellar,
    reproduce_contrasts,
    reproduce_figures,
    reproduce_forcefield,
    reproduce_sensitivity,
    reproduce_sensorimotor,
    reproduce_table1,
    reproduce_table2,
)
from tacitarm.reporting.text import claims_to_json, to_csv, to_json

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


# --- what is there, and how long it takes ------------------------------------------------------
def paper_run_steps() -> int:
    """Progress steps of :func:`tacitarm.experiments.paper_runs.run_paper`: one per run.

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
        patient, Table 1 on the paper's engine (ODE), and the claims with the report.
    """
    if table2 is None:
        table2 = casadi_missing() is None
    return figures_steps() + (TABLE2_STEPS if table2 else 0) + 4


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


# --- everything ----------------------------------------------------------------------------------
class _Stopped(Exception):
    """Raised in the drawing thread at its next figure once the pipeline has failed."""


def _serialized(lock: threading.Lock, report: Progress) -> Progress:
    """``report`` called under ``lock``: the figures' thread and the solves share it."""
    if report is None:
        return None

    def call(*args: Any) -> Any:
        with lock:
            return report(*args)

    return call


class _Drawing:
    """Figs. 3-9 drawn on a second thread while the main thread solves Table 2.

    ``figures_in="thread"`` of :func:`reproduce_all`. The compiled loops
    release the interpreter's lock, but CasADi gives it up and takes it back
    at every call, so the solves and matplotlib mostly take turns (the
    default draws in a child process, :mod:`._figure_worker`). Every figure is
    built from the runs alone, on matplotlib's object API (no pyplot state),
    and written atomically.
    :meth:`result` joins the thread and raises what it raised; :meth:`stop`
    makes it stop before its next figure and waits for it, so that nothing is
    written after the pipeline has failed.
    """

    def __init__(self, draw: Callable[..., dict[str, list[Path]]], *args: Any, **kwargs: Any):
        self._halt = threading.Event()
        self._out: dict[str, list[Path]] | None = None
        self._error: BaseException | None = None
        report = kwargs.pop("progress", None)

        def each(message: str) -> None:
            if self._halt.is_set():
                raise _Stopped
            if report is not None:
                report(message)

        def work() -> None:
            try:
                self._out = draw(*args, progress=each, **kwargs)
            except BaseException as exc:  # handed to the main thread by result()
                self._error = exc

        self._thread = threading.Thread(target=work, name="tacitarm-figures", daemon=True)
        self._thread.start()

    def result(self) -> dict[str, list[Path]]:
        """The figures' paths, once drawn; raises what the drawing raised."""
        self._thread.join()
        if self._error is not None:
            raise self._error
        assert self._out is not None
        return self._out

    def stop(self) -> None:
        """Stop before the next figure and wait for the thread."""
        self._halt.set()
        self._thread.join()


def _prepare_table2(optimal: OptimalControlSettings, com: str, cancel: threading.Event) -> None:
    """Table 2's library compiled ahead, on a thread; a failure is the solve's to report."""
    try:
        table2_experiment.prepare(optimal, com=com, cancel=cancel)
    except Exception:  # the solve builds the same problem and reports what fails
        log.debug("Table 2's library was not prepared ahead", exc_info=True)


def reproduce_all(
    out: str | os.PathLike[str],
    *,
    formats: str | Sequence[str] = ("png",),
    engine: str = "native",
    integrator: str = "semi_implicit_euler",
    dt: float = 1e-3,
    com: str = "de_leva",
    energy: str = "abs_work",
    optimal: OptimalControlSettings | None = None,
    table2: bool | None = None,
    progress: Progress = None,
    solver_progress: Progress = None,
    figures_in: str = "process",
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
        The figures are drawn beside Table 2 and the experiments after it,
        so their messages come in among the others; both callables are
        called under one lock, one message at a time.
    solver_progress : callable, optional
        Called with a line on the optimiser's state during Table 2's solves
        (see :func:`reproduce_table2`).
    figures_in : {"process", "thread"}
        Where Figs. 3-9 are drawn beside the rest: ``"process"`` (default), a
        child Python of their own, started at once and sent the runs
        (:mod:`tacitarm.reporting._figure_worker`; its answer is checked
        file by file), this process drawing what the child has not begun
        once the rest is done (where no child can start, a thread, with a
        warning); ``"thread"``, a thread of this process, where the drawing
        and the solves take turns with the interpreter's lock (slower: 7.9
        and 8.6 s against 5.7 and 6.4 s in all, two calls each in one warm
        process on the project's 2-core machine; to draw with a
        :func:`~tacitarm.reporting.figures.make_figures` replaced in this
        process).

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
    figures_in = choice("figures_in", figures_in, ("process", "thread"))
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
    lock = threading.Lock()  # one message at a time from the two threads
    progress, solver_progress = _serialized(lock, progress), _serialized(lock, solver_progress)
    drawing: _Drawing | FigureProcess | None = None
    ahead, stop_ahead = None, threading.Event()
    if table2:
        # the C compiler of Table 2's problem runs beside the loops' compiles (a cold cache:
        # about 14 s of another core); the solve waits for it, or finds it cached. The cache
        # folder is found here first: what finding it warns of is said on this thread
        cache_dir()
        ahead = threading.Thread(
            target=_prepare_table2,
            args=(optimal, com, stop_ahead),
            name="tacitarm-table2-lib",
            daemon=True,
        )
        ahead.start()
    try:
        if figures_in == "process":  # started now: it imports matplotlib beside the runs
            try:
                drawing = FigureProcess(progress)
            except (OSError, RuntimeError) as exc:
                log.warning("the figures are drawn on a thread: %s", exc)
        # Table 2 and FEL (b) of the contrasts solve the same two problems: solved once
        with shared_solutions():
            runs = paper_runs.run_paper(com=com, energy=energy, progress=progress, **sim)
            tab1 = table1_experiment.tabulate(runs.metrics, settings)
            files["table1.csv"] = write_text(path / "table1.csv", to_csv(tab1))
            # the figures need only the runs: drawn beside everything up to the claims
            if isinstance(drawing, FigureProcess):
                drawing.draw(runs, path / "figures", formats, list(fig.FIGURES))
            else:
                drawing = _Drawing(
                    fig.make_figures, runs, path / "figures", formats=formats, progress=progress
                )
            tab2 = None
            if table2:
                with _solver_progress(solver_progress):
                    tab2 = table2_experiment.table2(
                        optimal, com=com, energy=energy, progress=progress, **sim
                    )
                files["table2.json"] = write_text(path / "table2.json", to_json(tab2))
                files["table2.csv"] = write_text(path / "table2.csv", to_csv(tab2))
            elif missing_casadi is not None:
                log.warning("casadi is not installed: Table 2 is left out of the report")
            if progress:
                progress("contrasts: PD, tacit learning and feedback-error learning")
            con = contrasts_experiment.contrasts(com=com, energy=energy, **sim)
            files["contrasts.json"] = write_text(path / "contrasts.json", to_json(con))
            if progress:
                progress("the cerebellar patient")
            cb = cerebellar_experiment.cerebellar(levels=CEREBELLAR_LEVELS, com=com, **sim)
            files["cerebellar.json"] = write_text(path / "cerebellar.json", to_json(cb))
            if progress:
                progress("the paper's engine: Table 1 on ODE at the paper's settings")
            paper_engine = [
                s
                for s in engines_experiment.FULL_GRID
                if s.label == engines_experiment.PAPER_SETTING
            ]
            eng = engines_experiment.engines(paper_engine, com=com, energy=energy)
            files["engines.json"] = write_text(path / "engines.json", to_json(eng))
            skipped = [r["reason"] for r in eng.rows if r["status"] == "skipped"]
            eng_reason = f"needs the ODE library ({skipped[0]})" if skipped else None
            # the claims need no figure: checked while the last ones are drawn
            if progress:
                progress("claims and report")
            claims = claims_module.check_claims(
                runs, tab2, contrasts=con, cerebellar=cb, engines=eng
            )
            unchecked = claims_module.unchecked_claims(
                tab2, why_not, contrasts=con, cerebellar=cb, engines=eng, engines_reason=eng_reason
            )
            files["claims.json"] = write_text(path / "claims.json", claims_to_json(claims))
            if isinstance(drawing, FigureProcess):  # what the child has not begun, drawn here
                here: dict[str, list[Path]] = {}
                while (name := drawing.take()) is not None:
                    here |= fig.make_figures(
                        runs, path / "figures", formats=formats, progress=progress, only=(name,)
                    )
                there = drawing.result()
                for name in fig.FIGURES:  # what the child did not give back checked
                    if name not in here and name not in there:
                        here |= fig.make_figures(
                            runs, path / "figures", formats=formats, only=(name,)
                        )
                figure_paths = {k: (here | there)[k] for k in fig.FIGURES}
            else:
                figure_paths = drawing.result()
            files["figures"] = path / "figures"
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
        stop_ahead.set()  # its compiler killed: nothing compiles on after the pipeline ends
        if drawing is not None:
            drawing.stop()
        if ahead is not None:
            ahead.join(2.0)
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
        files={k: files[k] for k in ALL_PARTS if k in files},  # in ALL_PARTS' order
    )
