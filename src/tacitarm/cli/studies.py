"""``tacitarm reproduce`` beyond the paper: sensitivity, force field, contrasts, patient, noise.

Each command checks its options, calls its ``reproduce_*`` function of
:mod:`tacitarm.reporting.reproduce` and prints the result.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import Any

from tacitarm._progress import Progress
from tacitarm._validation import ParameterError, whole_steps
from tacitarm.cli._parser import (
    CYCLE_S,
    add_duration,
    add_engine,
    add_format,
    add_load,
    add_out,
    add_sim_options,
    add_table2_options,
    add_threads,
    check_cycles,
    check_dt,
    check_load,
    check_out_folder,
    check_seed,
    optimal_settings,
    positive_option,
    sim_kwargs,
)
from tacitarm.experiments import sensitivity as sens
from tacitarm.experiments.cerebellar import DEFAULT_LEVELS
from tacitarm.experiments.forcefield import FORCEFIELD_CONTROLLERS
from tacitarm.paper import PAPER_DURATION
from tacitarm.paper.published import TABLE1_TIMES
from tacitarm.reporting import reproduce
from tacitarm.reporting.text import to_csv, to_json, to_text


def add_parsers(what: Any) -> None:
    """The studies' subcommands of ``reproduce``, in the order of ``--help``."""
    _add_sensitivity(what)
    _add_forcefield(what)
    _add_contrasts(what)


def commands() -> dict[str, Callable[[argparse.Namespace], int]]:
    """Subcommand -> its function."""
    return {
        "sensitivity": sensitivity,
        "forcefield": forcefield,
        "contrasts": contrasts,
        "cerebellar": cerebellar,
        "sensorimotor": sensorimotor,
    }


# --- parsers -------------------------------------------------------------------------------------
def _add_sensitivity(what: Any) -> None:
    p = what.add_parser(
        "sensitivity",
        help="global sensitivity (SALib) of Table 1 to the paper's unstated parameters",
        description="Vary the centres of mass, the inertias, the hand load's own inertia, "
        "joint damping and armature over plausible ranges, rerun Table 1 for every setting, "
        "and report which parameter moves which cell and the setting closest to the paper's.",
    )
    p.add_argument(
        "--method",
        choices=sens.METHODS,
        default=sens.METHODS[0],
        help="sobol (Saltelli sampling, S1 and ST; default) or morris (mu*, sigma; cheaper)",
    )
    d = len(sens.parameter_space(False))
    runs = reproduce.TABLE1_STEPS  # a setting reruns Table 1
    p.add_argument(
        "--samples",
        type=int,
        default=None,
        metavar="N",
        help=f"Sobol: base samples, a power of 2 (N x {d + 2} settings of {runs} runs; "
        f"default {sens.DEFAULT_SAMPLES['sobol']}); Morris: trajectories (N x {d + 1} "
        f"settings; default {sens.DEFAULT_SAMPLES['morris']})",
    )
    p.add_argument("--seed", type=int, default=0, metavar="N", help="seed, >= 0 (default: 0)")
    p.add_argument(
        "--times",
        default=f"{PAPER_DURATION:g}",
        metavar="LIST",
        help=f"comma-separated Table 1 times [s] whose cells are analysed (default: "
        f"{PAPER_DURATION:g}; for example 10,70)",
    )
    add_duration(
        p,
        f"length of every run [s], a whole number of {CYCLE_S:g} s cycles, >= the largest of "
        f"--times (default: {PAPER_DURATION:g}, the paper's)",
    )
    p.add_argument(
        "--per-joint",
        action="store_true",
        help="one damping and one armature per joint instead of one shared value each",
    )
    add_threads(p)
    add_format(p, ("text", "json", "csv"))
    add_out(p, "sensitivity.json and sensitivity.csv")


def _add_forcefield(what: Any) -> None:
    p = what.add_parser(
        "forcefield",
        help="force-field adaptation: curl field on centre-out reaching, catch trials, washout",
    )
    known = list(FORCEFIELD_CONTROLLERS)
    names = ", ".join(known[:-1]) + f" and {known[-1]}"
    p.add_argument(
        "--controllers",
        default=None,
        metavar="LIST",
        help=f"comma-separated controllers, of {names} (default: all three; "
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
    add_engine(p)
    add_format(p, ("text", "json"))
    add_out(p, "forcefield.json")


def _add_contrasts(what: Any) -> None:
    con = what.add_parser(
        "contrasts",
        help="PD, tacit learning and feedback-error learning (FEL a and b) at 0 and 0.5 kg",
    )
    add_duration(
        con,
        f"length of every run [s], a whole number of {CYCLE_S:g} s cycles "
        f"(default: {PAPER_DURATION:g})",
    )
    add_format(con, ("text", "json"))
    add_out(con, "contrasts.json and contrasts.png/pdf")
    add_table2_options(con, "FEL (b)'s minimum-energy optimum (Table 2's problem)")
    add_sim_options(con)
    cer = what.add_parser(
        "cerebellar",
        help="the cerebellar patient: tacit learning impaired by degrees (C scaled 1 -> 0)",
    )
    cer.add_argument(
        "--levels",
        default=None,
        metavar="LIST",
        help="comma-separated fractions of the paper's C in [0, 1] (default: "
        f"{_levels_text(DEFAULT_LEVELS)})",
    )
    add_duration(cer)
    add_load(cer, 0.5)
    add_format(cer, ("text", "json"))
    add_out(cer, "cerebellar.json and the figures")
    add_sim_options(cer, energy=False)
    sm = what.add_parser(
        "sensorimotor",
        help="tacit learning under sensory delay (0-100 ms) and signal-dependent motor noise",
    )
    add_duration(sm)
    add_load(sm, 0.5)
    sm.add_argument("--seeds", type=int, default=3, metavar="N", help="seeds per noise level")
    add_format(sm, ("text", "json"))
    add_out(sm, "sensorimotor.json")


def _levels_text(levels: Any) -> str:
    items = [f"{x:g}" for x in levels]
    return ", ".join(items) if len(items) <= 4 else f"{items[0]}, {items[1]}, ..., {items[-1]}"


# --- checks --------------------------------------------------------------------------------------
def _parse_times(text: str) -> tuple[float, ...]:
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


def _print_result(args: argparse.Namespace, done: reproduce.Written, name: str) -> int:
    """Print a study's result (text or JSON) and, as text, where its files went."""
    if args.format == "json":
        print(to_json(done.result))
    else:
        n = done.n_figure_files
        print(to_text(done.result))
        print(
            f"JSON written to {done.files[name + '.json']}" + (f"; {n} figure files" if n else "")
        )
    return 0


# --- commands ------------------------------------------------------------------------------------
def sensitivity(args: argparse.Namespace) -> int:
    """``reproduce sensitivity``."""
    out = check_out_folder(args.out)
    times = _parse_times(args.times)
    duration = args.duration
    if not math.isfinite(duration) or duration <= 0 or whole_steps(duration, CYCLE_S) is None:
        raise ParameterError(
            f"--duration {duration!r}: the run's length [s] must be a whole number (>= 1) of "
            f"{CYCLE_S:g} s reaching cycles"
        )
    if max(times) > args.duration:
        raise ParameterError(
            f"--duration {args.duration!r}: must be >= the largest of --times ({max(times):g} s)"
        )
    positive_option("--threads", args.threads)
    check_seed(args.seed)
    n = sens.DEFAULT_SAMPLES[args.method] if args.samples is None else args.samples
    if n < 2 or (args.method == "sobol" and n & (n - 1)):
        allowed = "a power of 2, >= 2" if args.method == "sobol" else ">= 2"
        raise ParameterError(f"--samples must be {allowed} for --method {args.method}, got {n}")
    with Progress(reproduce.sensitivity_steps(n, args.method, args.per_joint)) as progress:
        done = reproduce.reproduce_sensitivity(
            out,
            samples=n,
            method=args.method,
            seed=args.seed,
            threads=args.threads,
            progress=progress,
            times=times,
            duration=args.duration,
            per_joint=args.per_joint,
        )
    result = done.result
    if args.format == "json":
        print(to_json(result))
    elif args.format == "csv":
        print(to_csv(result), end="")
    else:
        print(to_text(result), end="")
        print(
            f"JSON written to {done.files['sensitivity.json']}, CSV (one line per setting) to "
            f"{done.files['sensitivity.csv']}"
        )
    return 0


def forcefield(args: argparse.Namespace) -> int:
    """``reproduce forcefield``."""
    out = check_out_folder(args.out)
    if not (math.isfinite(args.load) and args.load >= 0.0):
        raise ParameterError(f"--load must be >= 0 [kg] and finite, got {args.load!r}")
    if not math.isfinite(args.b):
        raise ParameterError(f"--b must be a finite field strength [N s/m], got {args.b!r}")
    for option, value in (("--baseline", args.baseline), ("--learning", args.learning),
                          ("--washout", args.washout)):  # fmt: skip
        positive_option(option, value)
    if args.catch_every < 0:
        raise ParameterError(
            f"--catch-every must be >= 0 (0: no catch trials), got {args.catch_every}"
        )
    check_seed(args.seed)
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
    with Progress(len(kwargs.get("controllers", ())) or None) as progress:
        done = reproduce.reproduce_forcefield(
            out,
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
    return _print_result(args, done, "forcefield")


def contrasts(args: argparse.Namespace) -> int:
    """``reproduce contrasts``."""
    out = check_out_folder(args.out)
    check_dt(args.dt)
    duration = check_cycles(args.duration)
    with Progress(None) as progress:
        done = reproduce.reproduce_contrasts(
            out,
            duration=duration,
            optimal_settings=optimal_settings(args, need_casadi=False),
            com=args.com,
            energy=args.energy,
            progress=progress,
            **sim_kwargs(args),
        )
    return _print_result(args, done, "contrasts")


def cerebellar(args: argparse.Namespace) -> int:
    """``reproduce cerebellar``."""
    out = check_out_folder(args.out)
    check_dt(args.dt)
    duration = check_cycles(args.duration)
    load = check_load(args.load)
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
    with Progress(None) as progress:
        done = reproduce.reproduce_cerebellar(
            out,
            levels=levels,
            duration=duration,
            load=load,
            com=args.com,
            progress=progress,
            **sim_kwargs(args),
        )
    return _print_result(args, done, "cerebellar")


def sensorimotor(args: argparse.Namespace) -> int:
    """``reproduce sensorimotor``."""
    out = check_out_folder(args.out)
    duration = check_cycles(args.duration)
    load = check_load(args.load)
    if args.seeds < 1:
        raise ParameterError(f"--seeds must be >= 1, got {args.seeds}")
    with Progress(None) as progress:
        done = reproduce.reproduce_sensorimotor(
            out, seeds=args.seeds, load_kg=load, duration=duration, progress=progress
        )
    return _print_result(args, done, "sensorimotor")
