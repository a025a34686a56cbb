"""The ``tacitarm`` command line.

Every subcommand accepts only the options it uses; every error is one line
``tacitarm: error: ...`` on stderr with exit status 2, and Ctrl-C ends with
``tacitarm: interrupted`` and status 130. Every file is written under a
temporary name beside its final one and renamed when complete
(:mod:`tacitarm._io`), so an interrupted command leaves no truncated file.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO

from tacitarm._validation import ParameterError

log = logging.getLogger("tacitarm")

EXIT_ERROR = 2
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, as a shell reports a tool killed by a closed pipe

#: The reaching cycle every run is cut into [s] (eq. 3: 0.5 Hz).
_PERIOD = 2.0

_ENGINES = ("native", "mujoco")
_INTEGRATORS = ("semi_implicit_euler", "rk4")
_COMS = ("de_leva", "mid")
_CONTROLLERS = ("pd", "tacit", "high_gain_pd")
_COSTS = ("abs_work", "torque_squared")
_TRACKING = ("hard", "weighted")
_FIGURE_FORMATS = ("png", "svg", "pdf")
_SENSITIVITY_METHODS = ("sobol", "morris")


def _energy_readings() -> tuple[str, ...]:
    from tacitarm.metrics.cycles import ENERGY_READINGS

    return tuple(ENERGY_READINGS)


class _UsageError(Exception):
    """A command line that argparse rejects."""


class _Parser(argparse.ArgumentParser):
    """argparse, with its errors raised (``main`` prints them as one line).

    Abbreviated options are off: ``--format`` must not pass for ``--formats``.
    """

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message: str):  # type: ignore[override]
        raise _UsageError(f"{message} (see '{self.prog} --help')")


# --- options -------------------------------------------------------------------------------
def _add_out(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument(
        "--out",
        default="tacitarm-results",
        metavar="DIR",
        help=f"folder for {what} (default: ./tacitarm-results)",
    )


def _add_sim_options(p: argparse.ArgumentParser, *, energy: bool = True) -> None:
    g = p.add_argument_group("simulation")
    g.add_argument(
        "--engine", choices=_ENGINES, default="native", help="physics engine (default: native)"
    )
    g.add_argument(
        "--integrator",
        choices=_INTEGRATORS,
        default="semi_implicit_euler",
        help="integrator (default: semi_implicit_euler)",
    )
    g.add_argument(
        "--dt",
        type=float,
        default=1e-3,
        metavar="S",
        help="step [s], > 0, dividing the 2 s cycle into whole steps (default: 0.001)",
    )
    g.add_argument(
        "--com",
        choices=_COMS,
        default="de_leva",
        help="centres of mass: De Leva's (default) or mid-segment",
    )
    if energy:
        readings = _energy_readings()
        g.add_argument(
            "--energy",
            choices=readings,
            default="abs_work",
            help="energy reading of the metrics: "
            + ", ".join(readings)
            + " (default: abs_work; see tacitarm.metrics.cycles)",
        )


def _add_table2_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("Table 2 (model-based optimal control)")
    g.add_argument(
        "--intervals",
        type=int,
        default=50,
        metavar="N",
        help="collocation intervals per cycle (default: 50)",
    )
    g.add_argument(
        "--cost",
        choices=_COSTS,
        default="abs_work",
        help="the optimiser's cost (default: abs_work)",
    )
    g.add_argument(
        "--tracking",
        choices=_TRACKING,
        default="hard",
        help="how the endpoint is held on the target (default: hard)",
    )


def _add_formats(p: argparse.ArgumentParser, default: str, note: str = "") -> None:
    p.add_argument(
        "--formats",
        default=default,
        metavar="LIST",
        help=f"comma-separated figure formats, of {', '.join(_FIGURE_FORMATS)} "
        f"(default: {default}){note}",
    )


def _add_sensitivity_parser(what) -> None:
    p = what.add_parser(
        "sensitivity",
        help="global sensitivity (SALib) of Table 1 to the paper's unstated parameters",
        description="Vary the centres of mass, the inertias, the hand load's own inertia, "
        "joint damping and armature over plausible ranges, rerun Table 1 for every setting, "
        "and report which parameter moves which cell and the setting closest to the paper's.",
    )
    p.add_argument(
        "--method",
        choices=_SENSITIVITY_METHODS,
        default="sobol",
        help="sobol (Saltelli sampling, S1 and ST; default) or morris (mu*, sigma; cheaper)",
    )
    p.add_argument(
        "--samples",
        type=int,
        default=None,
        metavar="N",
        help="Sobol: base samples, a power of 2 (N x 9 settings of 6 runs; default 256); "
        "Morris: trajectories (N x 8 settings; default 64)",
    )
    p.add_argument("--seed", type=int, default=0, metavar="N", help="seed, >= 0 (default: 0)")
    p.add_argument(
        "--times",
        default="70",
        metavar="LIST",
        help="comma-separated Table 1 times [s] whose cells are analysed (default: 70; "
        "for example 10,70)",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=70.0,
        metavar="S",
        help="length of every run [s], a whole number of 2 s cycles, >= the largest of "
        "--times (default: 70, the paper's)",
    )
    p.add_argument(
        "--per-joint",
        action="store_true",
        help="one damping and one armature per joint instead of one shared value each",
    )
    p.add_argument(
        "--threads", type=int, default=None, metavar="N", help="numba threads (default: all cores)"
    )
    p.add_argument(
        "--format",
        choices=("text", "json", "csv"),
        default="text",
        help="what to print (default: text)",
    )
    _add_out(p, "sensitivity.json and sensitivity.csv")


def _add_forcefield_parser(what) -> None:
    p = what.add_parser(
        "forcefield",
        help="force-field adaptation: curl field on centre-out reaching, catch trials, washout",
    )
    p.add_argument(
        "--controllers",
        default=None,
        metavar="LIST",
        help="comma-separated controllers, of pd, tacit and fel_a (default: all three; "
        "fel_a's inverse-kinematics plan takes tens of seconds to build)",
    )
    p.add_argument(
        "--load", type=float, default=0.0, metavar="KG", help="hand load [kg], >= 0 (default: 0)"
    )
    p.add_argument(
        "--b",
        type=float,
        default=4.0,
        metavar="N_S_PER_M",
        help="curl field strength b [N s/m], finite (default: 4)",
    )
    for name, default, what_ in (("baseline", 16, "trials before the field"),
                                 ("learning", 64, "trials in the field"),
                                 ("washout", 16, "trials after the field")):  # fmt: skip
        p.add_argument(
            f"--{name}",
            type=int,
            default=default,
            metavar="N",
            help=f"{what_}, >= 1 (default: {default})",
        )
    p.add_argument(
        "--catch-every",
        type=int,
        default=8,
        metavar="N",
        help="every N-th field trial is a catch trial (field off), >= 0; 0 for none (default: 8)",
    )
    p.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the target order")
    p.add_argument(
        "--engine", choices=_ENGINES, default="native", help="physics engine (default: native)"
    )
    p.add_argument(
        "--format",
        choices=("text", "json"),
        default="text",
        help="what to print (default: text)",
    )
    _add_out(p, "forcefield.json")


def _add_contrast_parsers(what) -> None:
    con = what.add_parser(
        "contrasts",
        help="PD, tacit learning and feedback-error learning (FEL a and b) at 0 and 0.5 kg",
    )
    con.add_argument(
        "--duration",
        type=float,
        default=70.0,
        metavar="S",
        help="length of every run [s], a whole number of 2 s cycles (default: 70)",
    )
    con.add_argument(
        "--format", choices=("text", "json"), default="text", help="what to print (default: text)"
    )
    _add_out(con, "contrasts.json and contrasts.png/pdf")
    _add_sim_options(con)
    cer = what.add_parser(
        "cerebellar",
        help="the cerebellar patient: tacit learning impaired by degrees (C scaled 1 -> 0)",
    )
    cer.add_argument(
        "--levels",
        default=None,
        metavar="LIST",
        help="comma-separated fractions of the paper's C in [0, 1] (default: 1, 0.9, ..., 0)",
    )
    cer.add_argument(
        "--duration", type=float, default=70.0, metavar="S", help="run length [s] (default: 70)"
    )
    cer.add_argument(
        "--load", type=float, default=0.5, metavar="KG", help="hand load [kg] (default: 0.5)"
    )
    cer.add_argument(
        "--format", choices=("text", "json"), default="text", help="what to print (default: text)"
    )
    _add_out(cer, "cerebellar.json and the figures")
    _add_sim_options(cer, energy=False)
    sm = what.add_parser(
        "sensorimotor",
        help="tacit learning under sensory delay (0-100 ms) and signal-dependent motor noise",
    )
    sm.add_argument(
        "--duration", type=float, default=70.0, metavar="S", help="run length [s] (default: 70)"
    )
    sm.add_argument(
        "--load", type=float, default=0.5, metavar="KG", help="hand load [kg] (default: 0.5)"
    )
    sm.add_argument("--seeds", type=int, default=3, metavar="N", help="seeds per noise level")
    sm.add_argument(
        "--format", choices=("text", "json"), default="text", help="what to print (default: text)"
    )
    _add_out(sm, "sensorimotor.json")


def _parser() -> argparse.ArgumentParser:
    from tacitarm import __version__

    parser = _Parser(
        prog="tacitarm",
        description="Tacit learning for redundant multijoint arms (Hayashibe & Shimoda 2014).",
    )
    parser.add_argument("--version", action="version", version=f"tacitarm {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress to stderr")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    rep = sub.add_parser("reproduce", help="reproduce the paper's tables, figures and report")
    what = rep.add_subparsers(dest="what", required=True, metavar="WHAT")
    t1 = what.add_parser("table1", help="Table 1: PD, tacit and high-gain PD, 0 and 0.5 kg")
    t1.add_argument(
        "--format",
        choices=("text", "json", "csv"),
        default="text",
        help="what to print (default: text, the paper's layout)",
    )
    _add_out(t1, "table1.csv")
    _add_sim_options(t1)
    t2 = what.add_parser("table2", help="Table 2: model-based optimal control (needs casadi)")
    t2.add_argument(
        "--format",
        choices=("text", "json", "csv"),
        default="text",
        help="what to print (default: text)",
    )
    _add_out(t2, "table2.json and table2.csv")
    _add_table2_options(t2)
    _add_sim_options(t2)
    fig = what.add_parser("figures", help="Figs. 3-9 from the nine 70 s runs")
    _add_out(fig, "figures/")
    _add_formats(fig, "png,pdf")
    _add_sim_options(fig)
    _add_sensitivity_parser(what)
    _add_forcefield_parser(what)
    _add_contrast_parsers(what)
    allp = what.add_parser("all", help="tables, figures, claims.json and the HTML report")
    _add_out(allp, "everything")
    _add_formats(allp, "png,pdf", "; png is always written, for the report")
    _add_table2_options(allp)
    _add_sim_options(allp)

    run = sub.add_parser(
        "run", help="simulate a named scenario or an experiment file, print its cycles, save it"
    )
    run.add_argument(
        "scenario",
        metavar="SCENARIO|FILE.toml",
        help="scenario name (see 'tacitarm scenarios') or an experiment file without a sweep "
        "(the changes below are for scenarios only)",
    )
    g = run.add_argument_group("changes to the scenario")
    g.add_argument(
        "--controller",
        choices=_CONTROLLERS,
        default=None,
        help="controller, with its paper gains (default: the scenario's)",
    )
    g.add_argument(
        "--load",
        type=float,
        default=None,
        metavar="KG",
        help="hand load as the paper states it [kg], >= 0 (simulated: 0.3 times)",
    )
    g.add_argument(
        "--k",
        type=float,
        default=None,
        metavar="N_PER_M",
        help="task-space stiffness k [N/m] (paper: 20; high-gain PD: 80)",
    )
    g.add_argument(
        "--C",
        type=float,
        default=None,
        metavar="PER_S",
        help="tacit learning's integration gain C [1/s] (paper: 0.15)",
    )
    g.add_argument(
        "--tilt",
        type=float,
        default=None,
        metavar="DEG",
        help="tilt of the line [degrees], counterclockwise, replacing the scenario's",
    )
    g.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="simulated time [s] (default: the scenario's, 70 s)",
    )
    run.add_argument(
        "--format",
        choices=("text", "csv"),
        default="text",
        help="the per-cycle table as text (default) or CSV",
    )
    run.add_argument(
        "--save", default=None, metavar="FILE.npz", help="write the result to this .npz file"
    )
    _add_sim_options(run)

    sub.add_parser("scenarios", help="list the named scenarios and what each runs")

    sw = sub.add_parser(
        "sweep",
        help="run an experiment file's sweep into a resumable store (or --dry-run, --status)",
    )
    sw.add_argument("file", nargs="?", default=None, metavar="FILE.toml", help="experiment file")
    sw.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="the sweep's folder (runs.parquet, cycles.parquet); the same --out resumes",
    )
    sw.add_argument(
        "--dry-run",
        action="store_true",
        help="print the number of runs, the swept keys and a time estimate; run nothing",
    )
    sw.add_argument(
        "--status", default=None, metavar="DIR", help="print how far the sweep in DIR got"
    )
    g = sw.add_argument_group("where it runs")
    g.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="start a Dask LocalCluster of N worker processes (default: threads here)",
    )
    g.add_argument(
        "--scheduler",
        default=None,
        metavar="tcp://HOST:PORT",
        help="send the runs to this running Dask scheduler (same tacitarm on every worker)",
    )
    g.add_argument(
        "--threads",
        type=int,
        default=None,
        metavar="N",
        help="numba threads per chunk of runs (default: all cores)",
    )
    g.add_argument(
        "--chunk-size",
        type=int,
        default=None,
        metavar="N",
        help="runs per stored chunk (default: the store's choice)",
    )

    atlas = sub.add_parser(
        "atlas",
        help="the stability atlas of tacit learning: gain and load-by-direction sweeps, "
        "heat maps, report",
    )
    _add_out(atlas, "the atlas's sweeps, heat maps and report")
    atlas.add_argument(
        "--quick", action="store_true", help="a coarse, short atlas (minutes, for a first look)"
    )
    atlas.add_argument(
        "--threads",
        type=int,
        default=None,
        metavar="N",
        help="numba threads (default: all cores)",
    )

    anim = sub.add_parser("animate", help="animate the arm (GIF, or MP4 where ffmpeg exists)")
    src = anim.add_mutually_exclusive_group(required=True)
    src.add_argument("--result", metavar="FILE.npz", help="a saved result (from run --save)")
    src.add_argument("--scenario", help="a named scenario to simulate first (paper settings)")
    anim.add_argument("--out", default="arm.gif", help="output file, .gif or .mp4")
    anim.add_argument("--start", type=float, default=0.0, help="start time [s] (default: 0)")
    anim.add_argument(
        "--stop",
        type=float,
        default=None,
        help="stop time [s] (default: start + 10 or the end of the run)",
    )
    anim.add_argument("--fps", type=int, default=20, help="frames per second (default: 20)")
    anim.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="simulated seconds per second of animation (default: 1)",
    )
    return parser


def _value_options(parser: argparse.ArgumentParser) -> set[str]:
    """Every option string, in any subcommand, that takes a value."""
    out: set[str] = set()
    stack = [parser]
    while stack:
        p = stack.pop()
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                stack.extend(action.choices.values())
            elif action.option_strings and action.nargs != 0:
                out.update(action.option_strings)
    return out


def _is_negative_number(token: str) -> bool:
    if not token.startswith("-") or len(token) < 2:
        return False
    try:
        float(token)
    except ValueError:
        return False
    return True


def _join_negative_values(argv: Sequence[str], options: set[str]) -> list[str]:
    """``--dt -1e-3`` -> ``--dt=-1e-3``, so that argparse reads it as a value.

    argparse takes a token such as ``-1e-3`` for an option and answers
    "expected one argument"; joining it to its option with ``=`` makes both
    spellings give the same (clear) validation error.
    """
    out: list[str] = []
    i = 0
    argv = list(argv)
    while i < len(argv):
        tok = argv[i]
        if tok == "--":
            out.extend(argv[i:])
            break
        if tok in options and i + 1 < len(argv) and _is_negative_number(argv[i + 1]):
            out.append(f"{tok}={argv[i + 1]}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


# --- checks made before any work -------------------------------------------------------------
def _check_dt(dt: float) -> float:
    if not math.isfinite(dt) or dt <= 0.0:
        raise ParameterError(f"--dt {dt!r}: the step dt [s] must be > 0 and finite")
    steps = round(_PERIOD / dt)
    if steps < 2 or abs(steps * dt - _PERIOD) > 1e-9 * _PERIOD:
        raise ParameterError(
            f"--dt {dt!r}: the {_PERIOD:g} s reaching cycle must be a whole number (>= 2) of "
            f"steps of dt [s], got {_PERIOD:g} / {dt!r} = {_PERIOD / dt:.6g} steps "
            "(for example 0.001, 0.0005 or 0.002)"
        )
    return dt


def _check_out_folder(out: str) -> Path:
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise ParameterError(f"--out {out!r} is an existing file; --out must be a folder")
    return path


def _check_out_file(out: str, option: str) -> Path:
    path = Path(out)
    if path.is_dir():
        raise ParameterError(f"{option} {out!r} is a folder; {option} must name a file")
    if path.parent.exists() and not path.parent.is_dir():
        raise ParameterError(f"{option} {out!r}: {str(path.parent)!r} is a file, not a folder")
    return path


def _parse_formats(text: str, *, need_png: bool = False) -> tuple[str, ...]:
    items = tuple(dict.fromkeys(x.strip() for x in text.split(",") if x.strip()))
    bad = [x for x in items if x not in _FIGURE_FORMATS]
    if bad or not items:
        raise ParameterError(
            f"--formats {text!r}: each format must be one of {list(_FIGURE_FORMATS)}, "
            f"comma-separated, got {bad or 'none'}"
        )
    if need_png and "png" not in items:
        items = ("png", *items)
    return items


def _sim_kwargs(args) -> dict[str, Any]:
    return {"engine": args.engine, "integrator": args.integrator, "dt": args.dt}


def _settings(args) -> dict[str, Any]:
    """The run's settings, shown on the report and in the tables."""
    st = {**_sim_kwargs(args), "com": args.com, "energy": args.energy}
    for key in ("intervals", "cost", "tracking"):
        if hasattr(args, key):
            st[f"table2 {key}"] = getattr(args, key)
    return st


# --- progress ------------------------------------------------------------------------------------
class _Progress:
    """What is running and how far, on stderr.

    On a terminal a tqdm bar (the current step as its description); otherwise
    plain lines, one per step, never carriage returns. Called with a message
    at the start of each step, as the experiments' ``progress=`` callbacks are;
    :meth:`frames` reports frames written by ``animate``.
    """

    def __init__(self, total: int | None = None, stream: TextIO | None = None) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.total = total
        self.count = 0
        self.t0 = time.perf_counter()
        self.bar = None
        self._tenth = -1
        isatty = getattr(self.stream, "isatty", None)
        self.tty = bool(isatty and isatty())

    def __enter__(self) -> _Progress:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(complete=exc_type is None)

    def _make_bar(self, total: int | None, unit: str, desc: str):
        try:
            from tqdm import tqdm
        except ImportError:  # plain lines instead
            self.tty = False
            return None
        try:  # a terminal that reports no size (some ptys) gets 80 x 24
            size = os.get_terminal_size(self.stream.fileno())
            width, height = size.columns, size.lines
        except (AttributeError, OSError, ValueError):
            width = height = 0
        return tqdm(
            total=total,
            desc=desc,
            file=self.stream,
            unit=unit,
            leave=False,
            dynamic_ncols=width > 0,
            ncols=None if width > 0 else 80,
            nrows=None if height > 0 else 24,
        )

    def __call__(self, message: str) -> None:
        self.count += 1
        if self.tty:
            if self.bar is None:
                self.bar = self._make_bar(self.total, "step", message)
            if self.bar is not None:
                self.bar.set_description_str(message, refresh=False)
                self.bar.update(self.count - 1 - self.bar.n)
                self.bar.refresh()
                return
        where = f"[{self.count}/{self.total}] " if self.total else ""
        elapsed = time.perf_counter() - self.t0
        print(f"[{elapsed:6.1f} s] {where}{message}", file=self.stream, flush=True)

    def frames(self, done: int, total: int) -> None:
        """``done`` of ``total`` frames written."""
        if self.tty:
            if self.bar is not None and self.bar.unit != "frame":  # the step bar gives way
                self.bar.close()
                self.bar = None
            if self.bar is None:
                self.bar = self._make_bar(total, "frame", "writing frames")
            if self.bar is not None:
                self.bar.update(done - self.bar.n)
                return
        tenth = 10 * done // max(total, 1)
        if tenth > self._tenth:
            self._tenth = tenth
            elapsed = time.perf_counter() - self.t0
            print(f"[{elapsed:6.1f} s] frame {done}/{total}", file=self.stream, flush=True)

    def close(self, complete: bool = True) -> None:
        """End the bar (if one was shown)."""
        if self.bar is not None:
            if complete and self.bar.total:
                self.bar.update(self.bar.total - self.bar.n)
            self.bar.close()
            self.bar = None


# --- commands ----------------------------------------------------------------------------------
def _write(path: Path, text: str) -> Path:
    from tacitarm._io import write_text

    return write_text(path, text)


def _table1(args) -> int:
    from tacitarm.experiments.table1 import table1

    out = _check_out_folder(args.out)
    _check_dt(args.dt)
    with _Progress(6) as progress:
        tab = table1(com=args.com, energy=args.energy, progress=progress, **_sim_kwargs(args))
    out.mkdir(parents=True, exist_ok=True)
    csv_path = _write(out / "table1.csv", tab.to_csv())
    if args.format == "json":
        print(tab.to_json())
    elif args.format == "csv":
        print(tab.to_csv(), end="")
    else:
        print(tab.to_text())
        print(f"CSV written to {csv_path}")
    return 0


def _import_table2():
    try:
        from tacitarm.experiments.table2 import table2
        from tacitarm.optimal.periodic import OptimalControlSettings
    except ImportError as exc:
        return None, None, str(exc)
    return table2, OptimalControlSettings, None


def _check_table2_options(args, *, need_casadi: bool) -> bool:
    """Check --intervals; return whether casadi is there (raise if needed and missing)."""
    missing = _import_table2()[2]
    if missing is not None and need_casadi:
        raise ParameterError(
            f"table2 needs casadi ({missing}); install it with pip install 'tacitarm[optimal]'"
        )
    if args.intervals < 2:
        raise ParameterError(f"--intervals must be >= 2, got {args.intervals}")
    return missing is None


def _run_table2(args, progress):
    table2, Settings, _ = _import_table2()
    oc = Settings(n_intervals=args.intervals, cost=args.cost, tracking=args.tracking)
    return table2(oc, com=args.com, energy=args.energy, progress=progress, **_sim_kwargs(args))


def _table2(args) -> int:
    out = _check_out_folder(args.out)
    _check_dt(args.dt)
    _check_table2_options(args, need_casadi=True)
    with _Progress(4) as progress:
        tab = _run_table2(args, progress)
    out.mkdir(parents=True, exist_ok=True)
    json_path = _write(out / "table2.json", tab.to_json())
    csv_path = _write(out / "table2.csv", tab.to_csv())
    if args.format == "json":
        print(tab.to_json())
    elif args.format == "csv":
        print(tab.to_csv(), end="")
    else:
        print(tab.to_text())
        print(f"JSON written to {json_path}, CSV to {csv_path}")
    return 0


def _import_figures():
    try:
        from tacitarm.experiments.figures import FIGURES, make_figures, run_paper
    except ImportError as exc:
        raise ParameterError(
            f"figures need matplotlib ({exc}); install it with pip install 'tacitarm[plots]'"
        ) from None
    try:
        import matplotlib  # noqa: F401
    except ImportError as exc:
        raise ParameterError(
            f"figures need matplotlib ({exc}); install it with pip install 'tacitarm[plots]'"
        ) from None
    return FIGURES, make_figures, run_paper


def _paper_runs(args, run_paper, progress):
    return run_paper(com=args.com, energy=args.energy, progress=progress, **_sim_kwargs(args))


def _figures(args) -> int:
    out = _check_out_folder(args.out)
    _check_dt(args.dt)
    formats = _parse_formats(args.formats)
    FIGURES, make_figures, run_paper = _import_figures()
    with _Progress(9 + len(FIGURES)) as progress:
        runs = _paper_runs(args, run_paper, progress)
        paths = make_figures(runs, out / "figures", formats=formats, progress=progress)
    for name, ps in paths.items():
        print(f"{name}: " + ", ".join(str(p) for p in ps))
    return 0


#: What ``reproduce all`` writes, in order.
_ALL_PARTS = (
    "table1.csv",
    "table2.json",
    "table2.csv",
    "figures",
    "contrasts.json",
    "cerebellar.json",
    "claims.json",
    "report.html",
)


def _all(args) -> int:
    from tacitarm.experiments.claims import (
        check_claims,
        claims_to_json,
        summary,
        unchecked_claims,
    )
    from tacitarm.experiments.report import figure_notes, write_report
    from tacitarm.experiments.table1 import tabulate

    out = _check_out_folder(args.out)
    _check_dt(args.dt)
    formats = _parse_formats(args.formats, need_png=True)
    FIGURES, make_figures, run_paper = _import_figures()
    with_table2 = _check_table2_options(args, need_casadi=False)
    casadi_missing = _import_table2()[2]
    expected = [p for p in _ALL_PARTS if with_table2 or not p.startswith("table2")]
    out.mkdir(parents=True, exist_ok=True)
    # a report from an earlier run must not outlive a failed one
    for stale in ("report.html", "claims.json"):
        (out / stale).unlink(missing_ok=True)
    done: list[str] = []
    steps = 9 + len(FIGURES) + (4 if with_table2 else 0) + 1 + 2
    try:
        with _Progress(steps) as progress:
            runs = _paper_runs(args, run_paper, progress)
            tab1 = tabulate(runs.metrics, _settings(args))
            _write(out / "table1.csv", tab1.to_csv())
            done.append("table1.csv")
            tab2 = None
            if with_table2:
                tab2 = _run_table2(args, progress)
                _write(out / "table2.json", tab2.to_json())
                done.append("table2.json")
                _write(out / "table2.csv", tab2.to_csv())
                done.append("table2.csv")
            else:
                log.warning("casadi is not installed: Table 2 is left out of the report")
            paths = make_figures(runs, out / "figures", formats=formats, progress=progress)
            done.append("figures")
            from tacitarm.experiments.cerebellar import cerebellar
            from tacitarm.experiments.contrasts import contrasts

            progress("contrasts: PD, tacit learning and feedback-error learning")
            con = contrasts(com=args.com, energy=args.energy, **_sim_kwargs(args))
            _write(out / "contrasts.json", con.to_json())
            done.append("contrasts.json")
            progress("the cerebellar patient")
            cb = cerebellar(levels=(1.0, 0.5, 0.2, 0.0), com=args.com, **_sim_kwargs(args))
            _write(out / "cerebellar.json", cb.to_json())
            done.append("cerebellar.json")
            progress("claims and report")
            claims = check_claims(runs, tab2, contrasts=con, cerebellar=cb)
            reason = None if casadi_missing is None else f"needs casadi ({casadi_missing})"
            unchecked = unchecked_claims(tab2, reason, contrasts=con, cerebellar=cb)
            _write(out / "claims.json", claims_to_json(claims))
            done.append("claims.json")
            report = write_report(
                out / "report.html",
                table1=tab1,
                table2=tab2,
                figures=paths,
                claims=claims,
                settings=_settings(args),
                notes=figure_notes(runs, claims),
                unchecked=unchecked,
                table2_missing=f"Not computed: casadi is not installed ({casadi_missing}).",
                contrasts=con,
                cerebellar=cb,
            )
            done.append("report.html")
    except BaseException as exc:
        missing = [p for p in expected if p not in done]
        exc.add_note(f"no report was written; missing: {', '.join(missing)} (in {out})")
        raise
    print(tab1.to_text())
    if tab2 is not None:
        print(tab2.to_text())
    print()
    print(summary(claims))
    for c in claims:
        print(f"[{c.verdict}] {c.text}: {c.ours}")
    for u in unchecked:
        print(f"[not checked] {u.text}: {u.reason}")
    print(
        f"\nreport written to {report}; claims in {out / 'claims.json'}; "
        f"figures in {out / 'figures'}"
    )
    return 0


def _scenario_from_args(args):
    from tacitarm.experiments.presets import scenario

    for option, value, allowed, ok in (
        ("--load", args.load, ">= 0 [kg]", lambda x: x >= 0.0),
        ("--k", args.k, "> 0 [N/m]", lambda x: x > 0.0),
        ("--C", args.C, "> 0 [1/s]", lambda x: x > 0.0),
        ("--tilt", args.tilt, "a finite angle [degrees]", lambda x: True),
    ):
        if value is not None and not (math.isfinite(value) and ok(value)):
            raise ParameterError(f"{option} must be {allowed}, got {value!r}")
    if args.C is not None and (args.controller or scenario(args.scenario).controller) != "tacit":
        ctrl = args.controller or scenario(args.scenario).controller
        raise ParameterError(
            f"--C {args.C!r}: C is tacit learning's integration gain; controller {ctrl!r} does "
            "not use it (use --C with a tacit scenario or --controller tacit)"
        )
    sc = scenario(args.scenario, com=args.com)
    return sc.with_changes(
        controller=args.controller,
        load_kg=args.load,
        k=args.k,
        C=args.C,
        tilt_deg=args.tilt,
        duration=args.duration,
    )


def _check_duration(duration: float, dt: float) -> None:
    if not math.isfinite(duration) or duration <= 0.0:
        raise ParameterError(f"--duration {duration!r}: the duration [s] must be > 0 and finite")
    steps = round(duration / dt)
    if steps < 1 or abs(steps * dt - duration) > 1e-9 * duration:
        raise ParameterError(
            f"--duration {duration!r}: must be a whole number of steps of --dt {dt!r}, "
            f"got {duration / dt:.6g} steps"
        )
    if duration < _PERIOD:
        raise ParameterError(
            f"--duration {duration!r}: must be at least one {_PERIOD:g} s reaching cycle"
        )


def _cycle_table(m, fmt: str) -> str:
    cols = (
        "t_end_s",
        "error_rms_m",
        "energy_j",
        "energy_ff_j",
        "energy_fb_j",
        "share_ff",
        "share_fb",
    )
    rows = [
        (
            m.t_end[i],
            m.error_rms[i],
            m.energy[i],
            m.energy_ff[i],
            m.energy_fb[i],
            m.share_ff[i],
            m.share_fb[i],
        )
        for i in range(len(m))
    ]
    if fmt == "csv":
        lines = [",".join(cols)] + [",".join(repr(float(x)) for x in r) for r in rows]
        return "\n".join(lines) + "\n"
    head = (
        f"{'t_end [s]':>9} {'error [m]':>9} {'energy [J]':>10} {'FF [J]':>8} {'FB [J]':>8} "
        f"{'FF share':>8} {'FB share':>8}"
    )
    lines = [head]
    for t, e, E, ff, fb, sff, sfb in rows:
        lines.append(
            f"{t:>9g} {e:>9.4f} {E:>10.2f} {ff:>8.2f} {fb:>8.2f} "
            f"{100 * sff:>7.1f}% {100 * sfb:>7.1f}%"
        )
    return "\n".join(lines) + "\n"


def _is_experiment_file(name: str) -> bool:
    """A name ending in .toml, or an existing file that is not a scenario's name."""
    if name.endswith(".toml"):
        return True
    from tacitarm.experiments.presets import scenario_names

    return name not in scenario_names() and Path(name).is_file()


#: Options of ``run`` for named scenarios: (attribute, option, default, key in an experiment file).
_SCENARIO_OPTIONS = (
    ("controller", "--controller", None, "run.controller"),
    ("load", "--load", None, "run.load_kg"),
    ("k", "--k", None, "run.gains.k"),
    ("C", "--C", None, "run.gains.C"),
    ("tilt", "--tilt", None, "run.task.tilt_deg"),
    ("duration", "--duration", None, "run.duration_s"),
    ("engine", "--engine", "native", "run.engine"),
    ("integrator", "--integrator", "semi_implicit_euler", "run.integrator"),
    ("dt", "--dt", 1e-3, "run.dt_s"),
    ("com", "--com", "de_leva", "run.com"),
)


def _describe_spec(spec: dict[str, Any]) -> str:
    """One line: controller and gains, load, task, field and duration of a run table."""
    g = spec["gains"]
    gain = f"k {g['k']:g} N/m"
    if spec["controller"] == "tacit":
        c = g["C"]
        gain += f", C {c:g} 1/s" if isinstance(c, float) else f", C {c} 1/s"
    task = spec["task"]
    if task["kind"] == "line":
        what = f"line tilted {task['tilt_deg']:g} deg at {task['frequency_hz']:g} Hz"
    else:
        what = (
            f"centre-out, {task['n_targets']} targets at {task['radius_m']:g} m, "
            f"{task['n_trials']} trials"
        )
    fld = spec["field"]
    if fld["kind"] == "curl":
        what += f", curl field b {fld['b']:g} N s/m"
    elif fld["kind"] == "matrix":
        what += f", velocity field B {fld['B']} N s/m"
    return (
        f"{spec['controller']} ({gain}); {spec['arm']} arm, load {spec['load_kg']:g} kg "
        f"(times {spec['mass_scale']:g}); {what}; {spec['duration_s']:g} s"
    )


def _load_experiment_file(name: str):
    from tacitarm.sweeps.experiment import load_experiment

    path = Path(name)
    if not path.is_file():
        raise ParameterError(f"experiment file {name!r} does not exist")
    return load_experiment(path)


def _run_file(args) -> int:
    from tacitarm.simulation.batch import simulate_batch
    from tacitarm.sweeps.experiment import build_run

    for attr, option, default, key in _SCENARIO_OPTIONS:
        if getattr(args, attr) != default:
            raise ParameterError(
                f"{option} changes a named scenario; an experiment file sets its own runs "
                f"(set {key} in {args.scenario!r})"
            )
    save = None
    if args.save:
        save = _check_out_file(args.save, "--save")
    exp = _load_experiment_file(args.scenario)
    if exp.swept_columns():
        raise ParameterError(
            f"{args.scenario!r} holds a sweep of {exp.n_runs} runs (over "
            f"{', '.join(exp.swept_columns())}); run it with 'tacitarm sweep "
            f"{args.scenario} --out DIR' ('--dry-run' to see it first)"
        )
    spec = exp.spec(0)
    record = "full" if save is not None and spec["record"] == "cycles" else spec["record"]
    with _Progress(1) as progress:
        progress(f"simulating {exp.name}, {spec['duration_s']:g} s")
        batch = simulate_batch([build_run(spec)], record=record)
    st = batch.status[0]
    if st["status"] != "ok":
        raise RuntimeError(
            f"{exp.name}: the run diverged at t = {st['t_stop_s']:g} s ({st['joint']}: "
            f"{st['reason']})"
        )
    m = batch.segment_metrics(0, energy=args.energy)
    if args.format == "csv":
        print(_cycle_table(m, "csv"), end="")
    else:
        unit = "cycles" if spec["task"]["kind"] == "line" else "trials"
        print(f"{exp.name}: {_describe_spec(spec)}")
        print(f"{len(m)} {unit}, energy reading {args.energy}; shares are each over the total")
        print(_cycle_table(m, "text"), end="")
    if save is not None:
        if str(save.parent):
            save.parent.mkdir(parents=True, exist_ok=True)
        path = batch.results[0].save(save)
        print(f"result saved to {path}", file=sys.stderr if args.format == "csv" else sys.stdout)
    return 0


def _run(args) -> int:
    from tacitarm.metrics.cycles import cycle_metrics

    if _is_experiment_file(args.scenario):
        return _run_file(args)
    _check_dt(args.dt)
    save = None
    if args.save:
        save = _check_out_file(args.save, "--save")
    sc = _scenario_from_args(args)
    _check_duration(sc.duration, args.dt)
    with _Progress(1) as progress:
        progress(f"simulating {sc.name}, {sc.duration:g} s")
        res = sc.run(**_sim_kwargs(args))
    m = cycle_metrics(res, energy=args.energy)
    if args.format == "csv":
        print(_cycle_table(m, "csv"), end="")
    else:
        print(f"{sc.name}: {sc.describe()}")
        print(f"{len(m)} cycles, energy reading {args.energy}; shares are each over the total")
        print(_cycle_table(m, "text"), end="")
    if save is not None:
        if str(save.parent):
            save.parent.mkdir(parents=True, exist_ok=True)
        path = res.save(save)
        print(f"result saved to {path}", file=sys.stderr if args.format == "csv" else sys.stdout)
    return 0


def _positive_option(option: str, value: int | None) -> None:
    if value is not None and value < 1:
        raise ParameterError(f"{option} must be >= 1, got {value}")


def _import_sweeps(what: str):
    try:
        from tacitarm.sweeps import runner, store
    except ImportError as exc:
        raise ParameterError(
            f"{what} needs the sweeps extra ({exc}); install it with pip install "
            "'tacitarm[sweeps]'"
        ) from None
    return runner, store


def _values_text(values: list[Any]) -> str:
    if len(values) <= 6:
        return ", ".join(f"{x:g}" if isinstance(x, float) else str(x) for x in values)
    a, b = values[0], values[-1]
    ends = [f"{x:g}" if isinstance(x, float) else str(x) for x in (a, b)]
    return f"{ends[0]} ... {ends[1]}"


def _dry_run(exp, args) -> int:
    from tacitarm.sweeps.experiment import check_sweep

    specs = exp.specs()
    check_sweep(specs)  # what the sweep would refuse, the dry run refuses too
    durations = sorted({s["duration_s"] for s in specs})
    steps = exp.total_steps()
    threads = args.threads
    if threads is None:
        threads = os.cpu_count() or 1
    where = f" ({exp.source})" if exp.source else ""
    print(f"experiment {exp.name!r}{where}: {exp.n_runs} runs, digest {exp.digest()[:12]}")
    cols = exp.swept_columns()
    if cols:
        parts = []
        for key in cols:
            if key in exp.sweep["grid"]:
                vals = exp.sweep["grid"][key]
                parts.append(f"{key} ({len(vals)} values: {_values_text(vals)})")
            else:
                smp = exp.sweep["sample"]
                lo, hi = smp["ranges"][key]
                scale = ", log" if key in smp["log"] else ""
                parts.append(f"{key} ({smp['method']} sample of {smp['n']} in [{lo:g}, {hi:g}]"
                             f"{scale})")  # fmt: skip
        print("swept: " + "; ".join(parts))
    else:
        print("swept: nothing (a single run; 'tacitarm run' prints its cycles)")
    span = f"{durations[0]:g} s" if len(durations) == 1 else (
        f"{durations[0]:g} to {durations[-1]:g} s"
    )  # fmt: skip
    print(f"runs of {span}; {steps:.3g} arm steps in all")
    from tacitarm.sweeps.experiment import FIXED_OVERHEAD_S, RUN_OVERHEAD_S, STEP_COST_S

    secs = exp.estimated_seconds(threads)
    print(
        f"estimated time: {secs:.3g} s on {threads} thread{'s' * (threads != 1)} here "
        f"({STEP_COST_S * 1e9:.0f} ns per arm step and thread, {RUN_OVERHEAD_S * 1e3:.2g} ms "
        f"per run and {FIXED_OVERHEAD_S:g} s per sweep, as measured on a 2-core machine; the "
        "process start and a first compile are not included)"
    )
    if args.out is not None and Path(args.out).is_dir():
        _, store = _import_sweeps("sweep --dry-run --out")
        try:
            info = store.status(args.out)
        except (ParameterError, OSError, KeyError):
            info = None
        if info is None:
            print(f"{args.out} holds no sweep yet")
        elif info.get("digest") == exp.digest():
            print(
                f"{args.out} holds {info['runs_done']} of {info['runs_total']} runs of this "
                "sweep; running it would resume"
            )
        else:
            print(
                f"{args.out} holds another experiment ({info.get('name')!r}); running this one "
                "there would be refused"
            )
    return 0


def _sweep(args) -> int:
    if args.status is not None:
        given = [o for o, x in (("FILE.toml", args.file), ("--out", args.out),
                                ("--dry-run", args.dry_run or None), ("--workers", args.workers),
                                ("--scheduler", args.scheduler), ("--threads", args.threads),
                                ("--chunk-size", args.chunk_size)) if x is not None]  # fmt: skip
        if given:
            raise ParameterError(
                f"--status DIR reads a sweep folder and takes nothing else, got {', '.join(given)}"
            )
        _, store = _import_sweeps("sweep --status")
        folder = Path(args.status)
        if not folder.is_dir():
            raise ParameterError(f"--status {args.status!r}: no such folder")
        print(store.format_status(store.status(folder)))
        return 0
    if args.file is None:
        raise ParameterError(
            "sweep needs an experiment FILE.toml (or --status DIR); see 'tacitarm sweep --help'"
        )
    for option, value in (("--workers", args.workers), ("--threads", args.threads),
                          ("--chunk-size", args.chunk_size)):  # fmt: skip
        _positive_option(option, value)
    if args.workers is not None and args.scheduler is not None:
        raise ParameterError(
            "give --workers N (a LocalCluster here) or --scheduler ADDRESS (a running "
            "cluster), not both"
        )
    if args.scheduler is not None and "://" not in args.scheduler:
        raise ParameterError(
            f"--scheduler {args.scheduler!r}: must be a Dask scheduler address such as "
            "tcp://HOST:PORT"
        )
    exp = _load_experiment_file(args.file)
    if args.dry_run:
        return _dry_run(exp, args)
    if args.out is None:
        raise ParameterError(
            "sweep needs --out DIR, the folder of its store (the same --out resumes it)"
        )
    out = _check_out_folder(args.out)
    runner, _ = _import_sweeps("sweep")
    try:
        summary = runner.run_sweep(
            exp,
            out,
            workers=args.workers,
            scheduler=args.scheduler,
            threads=args.threads,
            chunk_size=args.chunk_size,
        )
    except KeyboardInterrupt as exc:
        exc.add_note(f"the stored runs are kept; rerun the same command to resume into {out}")
        raise
    print(summary)
    print(
        f"tables: {out / 'runs.parquet'}, {out / 'cycles.parquet'} "
        f"(tacitarm.sweeps.load({str(out)!r}))"
    )
    return 0


def _print_result(result: Any) -> None:
    """Print what a library command returned: text, a summary, a mapping or paths."""
    if result is None:
        return
    text = getattr(result, "to_text", None)
    if callable(text):
        print(text())
    elif hasattr(result, "report") and hasattr(result, "findings"):  # the atlas's summary
        for line in result.findings:
            print(line)
        print(f"report written to {result.report}")
    elif isinstance(result, dict):
        for key, value in result.items():
            print(f"{key}: {value}")
    elif isinstance(result, (list, tuple)):
        for item in result:
            print(item)
    else:
        print(result)


def _atlas(args) -> int:
    out = _check_out_folder(args.out)
    try:
        from tacitarm.experiments.atlas import run_atlas
    except ImportError as exc:
        raise ParameterError(
            f"the atlas is not available ({exc}); it needs pip install 'tacitarm[sweeps,plots]'"
        ) from None
    _positive_option("--threads", args.threads)
    # progress as the sweeps show it: a tqdm bar on a terminal, else plain periodic lines
    result = run_atlas(out, quick=args.quick, threads=args.threads, progress=None)
    _print_result(result)
    return 0


def _parse_times(text: str) -> tuple[float, ...]:
    from tacitarm.experiments.paper import TABLE1_TIMES

    items = [x.strip() for x in text.split(",") if x.strip()]
    allowed = ", ".join(f"{t:g}" for t in TABLE1_TIMES)
    out = []
    for item in items:
        try:
            t = float(item)
        except ValueError:
            t = math.nan
        if t not in TABLE1_TIMES:
            raise ParameterError(
                f"--times {text!r}: each time must be one of Table 1's ({allowed}) [s], "
                f"comma-separated, got {item!r}"
            )
        out.append(t)
    if not out:
        raise ParameterError(f"--times {text!r}: give at least one of Table 1's times ({allowed})")
    return tuple(sorted(set(out)))


def _sensitivity(args) -> int:
    out = _check_out_folder(args.out)
    times = _parse_times(args.times)
    duration = args.duration
    cycles = round(duration / _PERIOD) if math.isfinite(duration) else 0
    if cycles < 1 or abs(cycles * _PERIOD - duration) > 1e-9 * duration:
        raise ParameterError(
            f"--duration {duration!r}: the run's length [s] must be a whole number (>= 1) of "
            f"{_PERIOD:g} s reaching cycles"
        )
    if max(times) > args.duration:
        raise ParameterError(
            f"--duration {args.duration!r}: must be >= the largest of --times ({max(times):g} s)"
        )
    _positive_option("--threads", args.threads)
    if args.seed < 0:
        raise ParameterError(f"--seed must be >= 0, got {args.seed}")
    from tacitarm.experiments import sensitivity as sens

    n = sens.DEFAULT_SAMPLES[args.method] if args.samples is None else args.samples
    if n < 2 or (args.method == "sobol" and n & (n - 1)):
        allowed = "a power of 2, >= 2" if args.method == "sobol" else ">= 2"
        raise ParameterError(f"--samples must be {allowed} for --method {args.method}, got {n}")
    d = len(sens.parameter_space(args.per_joint))
    settings = n * (d + 2 if args.method == "sobol" else d + 1)
    chunks = -(-settings // sens._CHUNK_SAMPLES)
    out.mkdir(parents=True, exist_ok=True)
    with _Progress(chunks) as progress:
        result = sens.sensitivity(
            samples=n,
            method=args.method,
            seed=args.seed,
            threads=args.threads,
            progress=progress,
            times=times,
            duration=args.duration,
            per_joint=args.per_joint,
        )
    json_path = _write(out / "sensitivity.json", result.to_json())
    csv_path = _write(out / "sensitivity.csv", result.to_csv())
    if args.format == "json":
        print(result.to_json())
    elif args.format == "csv":
        print(result.to_csv(), end="")
    else:
        print(result.to_text(), end="")
        print(f"JSON written to {json_path}, CSV (one line per setting) to {csv_path}")
    return 0


def _forcefield(args) -> int:
    out = _check_out_folder(args.out)
    if not (math.isfinite(args.load) and args.load >= 0.0):
        raise ParameterError(f"--load must be >= 0 [kg] and finite, got {args.load!r}")
    if not math.isfinite(args.b):
        raise ParameterError(f"--b must be a finite field strength [N s/m], got {args.b!r}")
    for option, value in (("--baseline", args.baseline), ("--learning", args.learning),
                          ("--washout", args.washout)):  # fmt: skip
        _positive_option(option, value)
    if args.catch_every < 0:
        raise ParameterError(
            f"--catch-every must be >= 0 (0: no catch trials), got {args.catch_every}"
        )
    if args.seed < 0:
        raise ParameterError(f"--seed must be >= 0, got {args.seed}")
    from tacitarm.experiments.forcefield import FORCEFIELD_CONTROLLERS, forcefield

    kwargs: dict[str, Any] = {}
    if args.controllers is not None:
        names = tuple(dict.fromkeys(x.strip() for x in args.controllers.split(",") if x.strip()))
        bad = [x for x in names if x not in FORCEFIELD_CONTROLLERS]
        if bad or not names:
            raise ParameterError(
                f"--controllers {args.controllers!r}: each must be one of "
                f"{list(FORCEFIELD_CONTROLLERS)}, comma-separated, got {bad or 'none'}"
            )
        kwargs["controllers"] = names
    n_runs = len(kwargs.get("controllers", ())) or None
    out.mkdir(parents=True, exist_ok=True)
    with _Progress(n_runs) as progress:
        result = forcefield(
            **kwargs,
            load_kg=args.load,
            b=args.b,
            baseline=args.baseline,
            learning=args.learning,
            washout=args.washout,
            catch_every=args.catch_every,
            seed=args.seed,
            engine=args.engine,
            progress=progress,
        )
    return _finish(
        args, result, out, "forcefield", ("tacitarm.plots.forcefield", "make_forcefield_figures")
    )


def _finish(args, res, out: Path, name: str, figures=None) -> int:
    """Write ``out/NAME.json`` and, where matplotlib is there, the figures; print the result.

    ``figures`` is ``(module, function)`` of a ``make_*_figures(res, out)`` that
    returns a list or a dict of lists of paths.
    """
    out.mkdir(parents=True, exist_ok=True)
    text = res.to_json()
    json_path = _write(out / f"{name}.json", text)
    n_figures = 0
    if figures is not None:
        import importlib

        try:
            make = getattr(importlib.import_module(figures[0]), figures[1])
        except ImportError:
            made = []
        else:
            made = make(res, out)
        n_figures = sum(map(len, made.values())) if isinstance(made, dict) else len(made)
    if args.format == "json":
        print(text)
    else:
        print(res.to_text())
        print(
            f"JSON written to {json_path}" + (f"; {n_figures} figure files" if n_figures else "")
        )
    return 0


def _duration_option(value: float) -> float:
    if not (math.isfinite(value) and value > 0.0):
        raise ParameterError(f"--duration must be > 0 [s] and finite, got {value!r}")
    cycles = round(value / 2.0)
    if cycles < 1 or abs(cycles * 2.0 - value) > 1e-9:
        raise ParameterError(f"--duration must be a whole number of 2 s cycles [s], got {value!r}")
    return value


def _load_option(value: float) -> float:
    if not (math.isfinite(value) and value >= 0.0):
        raise ParameterError(f"--load must be >= 0 [kg] and finite, got {value!r}")
    return value


def _contrasts(args) -> int:
    out = _check_out_folder(args.out)
    _check_dt(args.dt)
    duration = _duration_option(args.duration)
    from tacitarm.experiments.contrasts import contrasts

    with _Progress(None) as progress:
        res = contrasts(
            duration=duration,
            com=args.com,
            energy=args.energy,
            progress=progress,
            **_sim_kwargs(args),
        )
    return _finish(
        args, res, out, "contrasts", ("tacitarm.plots.contrasts", "make_contrast_figures")
    )


def _cerebellar(args) -> int:
    out = _check_out_folder(args.out)
    _check_dt(args.dt)
    duration = _duration_option(args.duration)
    load = _load_option(args.load)
    from tacitarm.experiments.cerebellar import DEFAULT_LEVELS, cerebellar

    levels = DEFAULT_LEVELS
    if args.levels is not None:
        try:
            levels = tuple(float(x) for x in args.levels.split(",") if x.strip())
        except ValueError:
            raise ParameterError(
                f"--levels must be comma-separated numbers in [0, 1], got {args.levels!r}"
            ) from None
        if not levels or any(not (0.0 <= x <= 1.0) for x in levels):
            raise ParameterError(
                f"--levels must be comma-separated numbers in [0, 1], got {args.levels!r}"
            )
    with _Progress(None) as progress:
        res = cerebellar(
            levels=levels,
            duration=duration,
            load=load,
            com=args.com,
            progress=progress,
            **_sim_kwargs(args),
        )
    return _finish(
        args, res, out, "cerebellar", ("tacitarm.plots.bastian", "make_cerebellar_figures")
    )


def _sensorimotor(args) -> int:
    out = _check_out_folder(args.out)
    duration = _duration_option(args.duration)
    load = _load_option(args.load)
    if args.seeds < 1:
        raise ParameterError(f"--seeds must be >= 1, got {args.seeds}")
    from tacitarm.experiments.sensorimotor import sensorimotor

    with _Progress(None) as progress:
        res = sensorimotor(seeds=args.seeds, load_kg=load, duration=duration, progress=progress)
    return _finish(args, res, out, "sensorimotor")


def _scenarios(args) -> int:
    from tacitarm.experiments.presets import scenario, scenario_names

    names = scenario_names()
    width = max(len(n) for n in names)
    for name in names:
        print(f"{name:<{width}}  {scenario(name).describe()}")
    return 0


def _animate(args) -> int:
    try:
        import matplotlib  # noqa: F401

        from tacitarm.plots.animation import MAX_FRAMES, animate_arm, frame_count
    except ImportError as exc:
        raise ParameterError(
            f"animate needs matplotlib ({exc}); install it with pip install 'tacitarm[plots]'"
        ) from None
    from tacitarm.simulation.result import SimulationResult

    out = _check_out_file(args.out, "--out")
    suffix = out.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ParameterError(
            f"--out {args.out!r}: the suffix must be .gif or .mp4, got {suffix!r}"
        )
    if args.fps < 1:
        raise ParameterError(f"--fps must be >= 1, got {args.fps}")
    if not math.isfinite(args.speed) or args.speed <= 0.0:
        raise ParameterError(f"--speed must be > 0 and finite, got {args.speed!r}")

    def check_frames(start: float, stop: float) -> None:
        n = frame_count(start, stop, args.fps, args.speed)
        if n > MAX_FRAMES:
            raise ParameterError(
                f"the animation would have {n} frames ((--stop {stop:g} - --start {start:g}) s "
                f"x --fps {args.fps} / --speed {args.speed:g}), more than the cap of "
                f"{MAX_FRAMES}; raise --speed, lower --fps or narrow --start/--stop"
            )

    if args.stop is not None and math.isfinite(args.stop) and args.stop > args.start:
        check_frames(args.start, args.stop)  # before any simulation
    with _Progress() as progress:
        if args.result:
            res = SimulationResult.load(args.result)
        else:
            from tacitarm.experiments.presets import scenario

            progress(f"simulating {args.scenario}")
            res = scenario(args.scenario).run()
        t_end = len(res.t) * res.dt
        stop = min(args.start + 10.0, t_end) if args.stop is None else args.stop
        if math.isfinite(stop) and stop > args.start:
            check_frames(args.start, stop)
        if out.parent != Path(""):
            out.parent.mkdir(parents=True, exist_ok=True)
        progress(f"writing {out}")
        path = animate_arm(
            res,
            out,
            start=args.start,
            stop=args.stop,
            fps=args.fps,
            speed=args.speed,
            progress=progress.frames,
        )
    print(f"animation written to {path}")
    return 0


def _dispatch(args) -> int:
    if args.command == "reproduce":
        return {
            "table1": _table1,
            "table2": _table2,
            "figures": _figures,
            "sensitivity": _sensitivity,
            "forcefield": _forcefield,
            "contrasts": _contrasts,
            "cerebellar": _cerebellar,
            "sensorimotor": _sensorimotor,
            "all": _all,
        }[args.what](args)
    return {
        "run": _run,
        "scenarios": _scenarios,
        "animate": _animate,
        "sweep": _sweep,
        "atlas": _atlas,
    }[args.command](args)


def _usage_hint(message: str, argv: Sequence[str]) -> str:
    """For options a subcommand does not take: name the subcommand and its help."""
    if "unrecognized arguments" not in message:
        return ""
    words = [t for t in argv if not t.startswith("-")]
    command = words[:2] if words[:1] == ["reproduce"] else words[:1]
    if not command:
        return ""
    name = "tacitarm " + " ".join(command)
    return f"; '{name}' does not take these (its options: '{name} --help')"


def _notes(exc: BaseException) -> str:
    notes = getattr(exc, "__notes__", None) or []
    return "".join(f"; {n}" for n in notes)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``tacitarm`` command; returns the exit status.

    0 on success, 2 for any error (one line ``tacitarm: error: ...`` on
    stderr), 130 when interrupted (Ctrl-C), 141 quietly when the reader of
    its output went away (``| head``; a sweep still finishes its store).
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    verbose = "-v" in argv or "--verbose" in argv
    try:
        parser = _parser()
        args = parser.parse_args(_join_negative_values(argv, _value_options(parser)))
        logging.basicConfig(
            level=logging.INFO if args.verbose else logging.WARNING,
            format="%(levelname)s %(name)s: %(message)s",
        )
        if not args.verbose:
            # dask.distributed sets its own loggers to INFO when imported, and with the root
            # logger configured above their records reach its handler: a LocalCluster then
            # prints some 35 lines per sweep. Its config, read at import (and by the worker
            # processes, which inherit the environment), keeps them to warnings.
            os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "warning")
        return _dispatch(args)
    except SystemExit as exc:  # --help and --version
        return exc.code if isinstance(exc.code, int) else 0
    except KeyboardInterrupt as exc:
        print(f"tacitarm: interrupted{_notes(exc)}", file=sys.stderr, flush=True)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # the reader of the output went away (``| head``): stop quietly, as other tools do;
        # stdout goes to /dev/null so that Python's flush at exit does not fail again
        with contextlib.suppress(OSError, ValueError):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except _UsageError as exc:
        print(f"tacitarm: error: {exc}{_usage_hint(str(exc), argv)}", file=sys.stderr)
        return EXIT_ERROR
    except (ParameterError, RuntimeError, OSError, ImportError) as exc:
        print(f"tacitarm: error: {exc}{_notes(exc)}", file=sys.stderr, flush=True)
        return EXIT_ERROR
    except Exception as exc:  # a bug: one line, the traceback with -v
        if verbose:
            log.exception("internal error")
        print(
            f"tacitarm: error: internal error {type(exc).__name__}: {exc}{_notes(exc)} "
            "(run with -v for the traceback)",
            file=sys.stderr,
            flush=True,
        )
        return EXIT_ERROR


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
