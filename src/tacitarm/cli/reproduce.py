"""``tacitarm reproduce``: the paper's tables, figures and report, and the studies beyond it.

Each subcommand checks its options, calls one function of
:mod:`tacitarm.reporting.reproduce` (which computes and writes the files)
and prints what it returned; ``engines`` calls
:func:`tacitarm.experiments.engines.engines` and prints its table.
``sensitivity``, ``forcefield``, ``contrasts``, ``cerebellar`` and
``sensorimotor`` are in :mod:`tacitarm.cli.studies`.
"""

from __future__ import annotations

import argparse
from typing import Any

from tacitarm._progress import Progress
from tacitarm.cli import studies
from tacitarm.cli._parser import (
    add_format,
    add_formats,
    add_out,
    add_sim_options,
    add_table2_options,
    add_threads,
    check_dt,
    check_out_folder,
    optimal_settings,
    parse_formats,
    positive_option,
    require_figures,
    sim_kwargs,
)
from tacitarm.experiments import engines as engines_experiment
from tacitarm.experiments import modelfree as modelfree_experiment
from tacitarm.reporting import reproduce
from tacitarm.reporting.text import claims_summary, to_csv, to_json, to_text


def add_parser(sub: Any) -> None:
    """``reproduce WHAT`` and its options."""
    rep = sub.add_parser("reproduce", help="reproduce the paper's tables, figures and report")
    what = rep.add_subparsers(dest="what", required=True, metavar="WHAT")
    t1 = what.add_parser("table1", help="Table 1: PD, tacit and high-gain PD, 0 and 0.5 kg")
    add_format(t1, ("text", "json", "csv"), "what to print (default: text, the paper's layout)")
    add_out(t1, "table1.csv")
    add_sim_options(t1)
    t2 = what.add_parser("table2", help="Table 2: model-based optimal control (needs casadi)")
    add_format(t2, ("text", "json", "csv"))
    add_out(t2, "table2.json and table2.csv")
    add_table2_options(t2)
    add_sim_options(t2)
    fig = what.add_parser("figures", help="Figs. 3-9 from the nine 70 s runs")
    add_out(fig, "figures/")
    add_formats(fig, "png")
    add_sim_options(fig)
    studies.add_parsers(what)
    _add_engines(what)
    _add_modelfree(what)
    allp = what.add_parser("all", help="tables, figures, claims.json and the HTML report")
    add_out(allp, "everything")
    add_formats(allp, "png", "; png is always written, for the report")
    add_table2_options(allp)
    add_sim_options(allp)


def _add_engines(what: Any) -> None:
    full, quick = len(engines_experiment.FULL_GRID), len(engines_experiment.QUICK_GRID)
    p = what.add_parser(
        "engines",
        help="Table 1's energies on native, MuJoCo and ODE (the paper's engine), beside the "
        "paper's",
        description="Run Table 1's six 70 s runs on the native engine, MuJoCo and the Open "
        "Dynamics Engine (both steppers; dt 1, 5 and 10 ms; ERP and CFM at ODE's defaults and "
        "a loose and a stiff setting; inertia as given and from capsule geometry), and set "
        "each last-cycle energy beside the paper's. An engine whose library is missing is "
        "skipped with the reason; a run that diverged is marked as such.",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help=f"the reduced grid ({quick} settings instead of {full}): native and the paper's "
        "ODE setting at 1 ms, ODE's quick stepper at 10 ms",
    )
    add_threads(p)
    add_format(p, ("text", "json"))


def _add_modelfree(what: Any) -> None:
    p = what.add_parser(
        "modelfree",
        help="model-free baselines with a cost (CMA-ES) beside tacit and the optimum",
        description="For 0 and 0.5 kg: tacit learning's run, CMA-ES on its gains and CMA-ES on "
        "a periodic torque profile (the plant in the loop, no model), beside the model-based "
        "optimum of Table 2 (needs casadi); energy, error, evaluations and wall time, and "
        "whether a model-free optimiser reaches the optimum's energy (needs cma).",
    )
    p.add_argument("--quick", action="store_true", help="small budgets and short runs")
    p.add_argument("--seed", type=int, default=1, help="CMA-ES's seed (default 1)")
    p.add_argument("--budget", type=int, default=None, help="plant evaluations of each search")
    add_threads(p)
    add_format(p, ("text", "json"))


def command(args: argparse.Namespace) -> int:
    """Run ``reproduce WHAT``."""
    commands = {
        "table1": table1,
        "table2": table2,
        "figures": figures,
        "engines": engines,
        "modelfree": modelfree,
        "all": everything,
        **studies.commands(),
    }
    return commands[args.what](args)


def _print_table(tab: Any, fmt: str, written: str) -> None:
    if fmt == "json":
        print(to_json(tab))
    elif fmt == "csv":
        print(to_csv(tab), end="")
    else:
        print(to_text(tab))
        print(written)


def table1(args: argparse.Namespace) -> int:
    """``reproduce table1``."""
    out = check_out_folder(args.out)
    check_dt(args.dt)
    with Progress(reproduce.TABLE1_STEPS) as progress:
        done = reproduce.reproduce_table1(
            out, com=args.com, energy=args.energy, progress=progress, **sim_kwargs(args)
        )
    _print_table(done.result, args.format, f"CSV written to {done.files['table1.csv']}")
    return 0


def engines(args: argparse.Namespace) -> int:
    """``reproduce engines``."""
    positive_option("--threads", args.threads)
    grid = engines_experiment.QUICK_GRID if args.quick else engines_experiment.FULL_GRID
    steps = len({s.dt for s in grid})
    with Progress(steps) as progress:
        result = engines_experiment.engines(
            quick=args.quick, threads=args.threads, progress=progress
        )
    print(to_json(result) if args.format == "json" else to_text(result))
    return 0


def modelfree(args: argparse.Namespace) -> int:
    """``reproduce modelfree``."""
    positive_option("--threads", args.threads)
    result = modelfree_experiment.modelfree(
        quick=args.quick, seed=args.seed, budget=args.budget, threads=args.threads
    )
    print(to_json(result) if args.format == "json" else to_text(result))
    return 0


def table2(args: argparse.Namespace) -> int:
    """``reproduce table2``."""
    out = check_out_folder(args.out)
    check_dt(args.dt)
    optimal = optimal_settings(args, need_casadi=True)
    with Progress(reproduce.TABLE2_STEPS) as progress:
        done = reproduce.reproduce_table2(
            out,
            optimal,
            com=args.com,
            energy=args.energy,
            progress=progress,
            solver_progress=progress.note,
            **sim_kwargs(args),
        )
    files = done.files
    _print_table(
        done.result,
        args.format,
        f"JSON written to {files['table2.json']}, CSV to {files['table2.csv']}",
    )
    return 0


def figures(args: argparse.Namespace) -> int:
    """``reproduce figures``."""
    out = check_out_folder(args.out)
    check_dt(args.dt)
    formats = parse_formats(args.formats)
    require_figures()
    with Progress(reproduce.figures_steps()) as progress:
        done = reproduce.reproduce_figures(
            out,
            formats=formats,
            com=args.com,
            energy=args.energy,
            progress=progress,
            **sim_kwargs(args),
        )
    for name, ps in done.figures.items():
        print(f"{name}: " + ", ".join(str(p) for p in ps))
    return 0


def everything(args: argparse.Namespace) -> int:
    """``reproduce all``."""
    out = check_out_folder(args.out)
    check_dt(args.dt)
    formats = parse_formats(args.formats, need_png=True)
    require_figures()
    optimal = optimal_settings(args, need_casadi=False)
    with Progress(reproduce.all_steps()) as progress:
        done = reproduce.reproduce_all(
            out,
            formats=formats,
            com=args.com,
            energy=args.energy,
            optimal=optimal,
            progress=progress,
            solver_progress=progress.note,
            **sim_kwargs(args),
        )
    print(to_text(done.table1))
    if done.table2 is not None:
        print(to_text(done.table2))
    print()
    print(claims_summary(done.claims))
    for c in done.claims:
        print(f"[{c.verdict}] {c.text}: {c.ours}")
    for u in done.unchecked:
        print(f"[not checked] {u.text}: {u.reason}")
    print(
        f"\nreport written to {done.report}; claims in {done.files['claims.json']}; "
        f"figures in {done.files['figures']}"
    )
    return 0
