"""``tacitarm run``: simulate a named scenario or an experiment file, print its cycles, save it."""

from __future__ import annotations

import argparse
import math
import os
import stat
import sys
from pathlib import Path
from typing import Any

from tacitarm._progress import Progress, format_duration
from tacitarm._registry import load_plugins
from tacitarm._validation import ParameterError, whole_steps
from tacitarm.cli._parser import (
    DEFAULT_ENGINE,
    add_controller,
    add_plugin_option,
    add_sim_options,
    check_controller,
    check_dt,
    check_engine,
    check_out_file,
    parse_engine_options,
    sim_kwargs,
)
from tacitarm.cli._worker import call_interruptibly
from tacitarm.metrics.cycles import CycleMetrics, cycle_metrics
from tacitarm.paper import CONTROLLER_NAMES, PAPER_DURATION, Scenario, scenario, scenario_names
from tacitarm.simulation import batch
from tacitarm.simulation.simulate import simulate
from tacitarm.spec import Experiment, RunSpec, load_experiment
from tacitarm.spec.cost import STEP_COST_S, step_cost_factor

#: The most steps (duration / dt) one ``tacitarm run`` takes: 1e6 s at the default 1 ms, some
#: 5-10 min here (a run and its records cost about 350 ns a step, single-threaded). The
#: library's own cap, :data:`tacitarm.simulation.batch.MAX_STEPS`, is ten times more.
MAX_RUN_STEPS = 10**9

#: Options of ``run`` for named scenarios: (attribute, option, default, key in an experiment file).
_SCENARIO_OPTIONS = (
    ("controller", "--controller", None, "run.controller"),
    ("load", "--load", None, "run.load_kg"),
    ("k", "--k", None, "run.gains.k"),
    ("C", "--C", None, "run.gains.C"),
    ("tilt", "--tilt", None, "run.task.tilt_deg"),
    ("duration", "--duration", None, "run.duration_s"),
    ("engine", "--engine", DEFAULT_ENGINE, "run.engine"),
    ("engine_option", "--engine-option", None, "run.engine_options"),
    ("integrator", "--integrator", batch.INTEGRATORS[0], "run.integrator"),
    ("dt", "--dt", 1e-3, "run.dt_s"),
    ("com", "--com", "de_leva", "run.com"),
)


def add_parser(sub: Any) -> None:
    """``run SCENARIO|FILE.toml`` and its options."""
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
    add_controller(g, "controller, with its paper gains (default: the scenario's)")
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
        help=f"simulated time [s] (default: the scenario's, {PAPER_DURATION:g} s); with --dt "
        f"at most {MAX_RUN_STEPS:.0e} steps ({MAX_RUN_STEPS * 1e-3:.0e} s at the default 1 ms)",
    )
    run.add_argument(
        "--format",
        choices=("text", "csv"),
        default="text",
        help="the per-cycle table as text (default) or CSV",
    )
    run.add_argument(
        "--save",
        default=None,
        metavar="FILE.npz",
        help="write the result to this file: a name ending in .npz in a folder that exists "
        "(an existing file there is replaced)",
    )
    add_plugin_option(run)
    add_sim_options(run, plugins=True)


# --- checks ------------------------------------------------------------------------------------
def _is_paper_controller(name: str | None) -> bool:
    """Whether ``name`` is none or one of the paper's controllers (a scenario's own kind)."""
    return name is None or name in CONTROLLER_NAMES


def _scenario_from_args(args: argparse.Namespace) -> Scenario:
    """The named scenario with the changes of the options (a plugin's controller aside)."""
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
    paper = _is_paper_controller(args.controller)
    return sc.with_changes(
        controller=args.controller if paper else None,
        load_kg=args.load,
        k=args.k if paper else None,
        C=args.C,
        tilt_deg=args.tilt,
        duration=args.duration,
    )


def _check_duration(duration: float, dt: float, period: float) -> None:
    if not math.isfinite(duration) or duration <= 0.0:
        raise ParameterError(f"--duration {duration!r}: the duration [s] must be > 0 and finite")
    if whole_steps(duration, dt) is None:
        raise ParameterError(
            f"--duration {duration!r}: must be a whole number of steps of --dt {dt!r}, "
            f"got {duration / dt:.6g} steps"
        )
    if duration < period:
        raise ParameterError(
            f"--duration {duration!r}: must be at least one {period:g} s reaching cycle"
        )


def check_steps(spec: RunSpec, duration: str, dt: str, where: str = "") -> None:
    """Refuse, before any work, a run of more than :data:`MAX_RUN_STEPS` steps.

    Parameters
    ----------
    spec : RunSpec
        The run (its duration, dt, engine and integrator).
    duration, dt : str
        How the duration and the step were given (``--duration``, ``run.duration_s``).
    where : str
        Where they were given, for the message (``" (in 'FILE.toml')"``).
    """
    engine = (spec.engine, spec.integrator, spec.engine_options)
    _check_step_count(spec.duration_s, spec.dt_s, duration, dt, *engine, where)


def _check_step_count(
    duration_s: float,
    dt_s: float,
    duration: str,
    dt: str,
    engine: str,
    integrator: str,
    options: Any = None,
    where: str = "",
) -> None:
    steps = round(duration_s / dt_s)
    if steps <= MAX_RUN_STEPS:
        return
    try:
        factor = step_cost_factor(engine, integrator, options)
    except ParameterError:
        factor = 1.0
    least = steps * STEP_COST_S * factor
    raise ParameterError(
        f"{duration} {duration_s:g} with {dt} {dt_s:g}{where} is {steps:,} steps, more than the "
        f"{MAX_RUN_STEPS:,} a 'tacitarm run' takes (at least {format_duration(least)} at "
        f"the cost model's {STEP_COST_S * 1e9 * factor:.0f} ns a step, several times that "
        f"with the run's records); shorten {duration} or raise {dt}"
    )


def _is_experiment_file(name: str) -> bool:
    """A name ending in .toml, or an existing file that is not a scenario's name."""
    if name.endswith(".toml"):
        return True
    return name not in scenario_names() and Path(name).is_file()


def load_experiment_file(name: str, *, expand: bool = True) -> Experiment:
    """The experiment file ``name``, or a one-line error if there is none.

    Parameters
    ----------
    name : str
        The file's path. A folder, a fifo or a device is named as such.
    expand : bool
        Resolve every run now (see :func:`tacitarm.load_experiment`).
    """
    path = Path(name)
    if not name:
        raise ParameterError("experiment file '': give the path of a .toml file")
    if not path.exists() and not path.is_symlink():
        raise ParameterError(f"experiment file {name!r} does not exist")
    return load_experiment(path, expand=expand)


# --- printing ----------------------------------------------------------------------------------
def cycle_table(m: CycleMetrics, fmt: str) -> str:
    """The per-cycle metrics as text (aligned columns) or CSV."""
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


def _print_cycles(args: argparse.Namespace, m: CycleMetrics, head: str, unit: str) -> None:
    if args.format == "csv":
        print(cycle_table(m, "csv"), end="")
    else:
        print(head)
        print(f"{len(m)} {unit}, energy reading {args.energy}; shares are each over the total")
        print(cycle_table(m, "text"), end="")


def _saved(args: argparse.Namespace, path: Path) -> None:
    print(f"result saved to {path}", file=sys.stderr if args.format == "csv" else sys.stdout)


def check_save(value: str) -> Path:
    """``--save``: a name ending in ``.npz``, in a folder that exists, not a device or a folder.

    Checked before any work: the result is written as an ``.npz`` under
    exactly this name (no suffix is added), and no folder is made for it.
    """
    path = Path(value)
    if value and not os.path.isdir(path) and not value.endswith(("/", os.sep)):
        if path.suffix != ".npz":
            got = f"the suffix {path.suffix!r}" if path.suffix else "no suffix"
            raise ParameterError(
                f"--save {value!r}: the name must end in .npz (the result is an .npz file), "
                f"got {got}"
            )
        parent = path.parent
        if not os.path.lexists(parent):
            raise ParameterError(
                f"--save {value!r}: the folder {str(parent)!r} does not exist; make it first "
                "or give a file in a folder that exists"
            )
        try:
            mode = os.stat(path).st_mode
        except OSError:
            mode = None  # no such file (yet), or a name the system refuses: checked below
        if mode is not None and not stat.S_ISREG(mode):
            raise ParameterError(
                f"--save {value!r} exists and is not a regular file (a device, a fifo or a "
                "socket); --save must name a file to write"
            )
    return check_out_file(value, "--save")


# --- commands ----------------------------------------------------------------------------------
#: The most steps ``run`` keeps without ``--save`` (200 s at 1 ms, about 50 MB): a longer run
#: prints its table from the per-cycle sums of the loop and judges its health (strayed,
#: spinning, unsettled) from every K-th step, K the smallest that keeps this many.
KEEP_STEPS = 200_000


def _run_spec(args: argparse.Namespace, spec: RunSpec, name: str, save: Path | None) -> int:
    """One run, whatever described it: simulate, print its cycles and health, save it.

    A scenario and an experiment file both arrive here as a :class:`tacitarm.RunSpec`,
    so they are run, described and judged alike: the result's health (strayed,
    spinning, unsettled) is issued as a warning either way.
    """
    record = spec.record if spec.record.startswith("every:") else "full"
    steps = whole_steps(spec.duration_s, spec.dt_s) or 0
    bounded = save is None and record == "full" and steps > KEEP_STEPS
    if bounded:  # the table from the per-cycle sums; the health from every K-th step
        record = f"every:{-(-steps // KEEP_STEPS)}"
    with Progress(1) as progress:
        progress(f"simulating {name}, {spec.duration_s:g} s")
        # in a worker thread, so that SIGTERM and Ctrl-C end a run of minutes at once
        result = call_interruptibly(simulate, spec, record=record)
        if bounded:
            sums = call_interruptibly(batch.simulate_batch, [spec], record="cycles")
            m = sums.segment_metrics(0, args.energy)
    if not bounded:
        m = cycle_metrics(result, energy=args.energy)
    unit = "cycles" if result.task.segment_kind == "cycle" else "trials"
    _print_cycles(args, m, f"{name}: {spec.describe()}", unit)
    if save is not None:
        _saved(args, result.save(save))
    return 0


def _run_file(args: argparse.Namespace) -> int:
    for attr, option, default, key in _SCENARIO_OPTIONS:
        if getattr(args, attr) != default:
            raise ParameterError(
                f"{option} changes a named scenario; an experiment file sets its own runs "
                f"(set {key} in {args.scenario!r})"
            )
    save = None
    if args.save is not None:
        save = check_save(args.save)
    exp = load_experiment_file(args.scenario)
    if exp.swept_columns():
        raise ParameterError(
            f"{args.scenario!r} holds a sweep of {exp.n_runs} runs (over "
            f"{', '.join(exp.swept_columns())}); run it with 'tacitarm sweep "
            f"{args.scenario} --out DIR' ('--dry-run' to see it first)"
        )
    spec = RunSpec(exp.spec(0))
    check_steps(spec, "run.duration_s", "run.dt_s", f" (in {args.scenario!r})")
    return _run_spec(args, spec, exp.name, save)


def command(args: argparse.Namespace) -> int:
    """Run ``run``."""
    load_plugins(args.plugin or [], "--plugin")
    if _is_experiment_file(args.scenario):
        return _run_file(args)
    if args.controller is not None:
        check_controller(args.controller, "--controller")
    engine = check_engine(args.engine, "--engine")
    options = parse_engine_options(args.engine_option, engine, "--engine-option")
    check_dt(args.dt)
    save = None
    if args.save is not None:
        save = check_save(args.save)
    sc = _scenario_from_args(args)
    _check_duration(sc.duration, args.dt, sc.task.period)
    _check_step_count(sc.duration, args.dt, "--duration", "--dt", engine, args.integrator, options)
    kw = sim_kwargs(args)
    spec = RunSpec(sc.to_table(), dt_s=kw["dt"], integrator=kw["integrator"], engine=engine)
    if options:
        spec = spec.replace(engine_options=options)
    name = sc.name
    if not _is_paper_controller(args.controller):
        # a controller of another kind than the scenario's (a plugin's, say): its own
        # default gains, with --k as its gain k if it has one
        label = f"controller {args.controller}"
        name = f"{name[:-1]}, {label})" if name.endswith(")") else f"{name} ({label})"
        changes: dict[str, Any] = {"controller": args.controller, "labels": {"scenario": name}}
        if args.k is not None:
            changes["gains"] = {"k": args.k}
        spec = spec.replace(**changes)
    return _run_spec(args, spec, name, save)
