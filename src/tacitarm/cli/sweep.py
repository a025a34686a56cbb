"""``tacitarm sweep``: run an experiment file's sweep into a resumable store (or look at one)."""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
from pathlib import Path
from typing import Any

from tacitarm._registry import load_plugins
from tacitarm._validation import ParameterError
from tacitarm.cli._parser import (
    add_plugin_option,
    add_threads,
    check_out_folder,
    positive_option,
)
from tacitarm.cli.run import load_experiment_file
from tacitarm.spec import (
    FIXED_OVERHEAD_S,
    RUN_OVERHEAD_S,
    STEP_COST_S,
    Experiment,
    check_sweep,
)
from tacitarm.sweeps import distributed, runner, store


def add_parser(sub: Any) -> None:
    """``sweep FILE.toml --out DIR`` (or ``--dry-run``, ``--status DIR``)."""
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
        help="send the runs to this running Dask scheduler, tcp://HOST:PORT or tls://HOST:PORT "
        "(same tacitarm on every worker; see the trust model in tacitarm.sweeps.distributed)",
    )
    add_threads(g, "numba threads per chunk of runs (default: all cores)")
    g.add_argument(
        "--chunk-size",
        type=int,
        default=None,
        metavar="N",
        help="runs per stored chunk (default: the store's choice)",
    )
    _add_tls_options(g)
    add_plugin_option(sw)


def _add_tls_options(g: Any) -> None:
    g.add_argument(
        "--tls-ca-file",
        default=None,
        metavar="FILE",
        help="mutual TLS: the PEM certificate of the cluster's certificate authority",
    )
    g.add_argument(
        "--tls-cert",
        default=None,
        metavar="FILE",
        help="mutual TLS: this client's PEM certificate (signed by that CA)",
    )
    g.add_argument(
        "--tls-key",
        default=None,
        metavar="FILE",
        help="mutual TLS: the key of --tls-cert, if not in the same file",
    )


def _values_text(values: list[Any]) -> str:
    if len(values) <= 6:
        return ", ".join(f"{x:g}" if isinstance(x, float) else str(x) for x in values)
    a, b = values[0], values[-1]
    ends = [f"{x:g}" if isinstance(x, float) else str(x) for x in (a, b)]
    return f"{ends[0]} ... {ends[1]}"


#: Runs up to which a dry run resolves every run table (exact digest, every run checked); a
#: larger sweep is counted and costed from its grid (about 1 ms a run table here: a dry run
#: of the 10^6 runs allowed resolved them all in 5 min 20 s and 9 GB).
DRY_RUN_EXPAND = 1000


def _dry_run(exp: Experiment, args: argparse.Namespace) -> int:
    if exp.n_runs <= DRY_RUN_EXPAND:
        exp.specs()  # every run resolved and checked, as the sweep would
    check_sweep([exp.run])  # what the sweep would refuse (record is never swept)
    durations = exp.durations()
    steps = exp.total_steps()
    threads = args.threads
    if threads is None:
        threads = os.cpu_count() or 1
    where = f" ({exp.source})" if exp.source else ""
    digest = f"digest {exp.digest()[:12]}" if exp.expanded else "digest when it runs"
    print(f"experiment {exp.name!r}{where}: {exp.n_runs} runs, {digest}")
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
    secs = exp.estimated_seconds(threads)
    print(
        f"estimated time: {secs:.3g} s on {threads} thread{'s' * (threads != 1)} here "
        f"({STEP_COST_S * 1e9:.0f} ns per arm step and thread, {RUN_OVERHEAD_S * 1e3:.2g} ms "
        f"per run and {FIXED_OVERHEAD_S:g} s per sweep, as measured on a 2-core machine; the "
        "process start and a first compile are not included)"
    )
    if not exp.expanded:
        values = sum(len(v) for v in exp.sweep["grid"].values())
        unchecked = exp.unchecked_values
        what = (
            f"{values - unchecked} of the {values} swept values"
            if unchecked
            else "each swept value"
        )
        print(
            f"checked: the file, its base run and {what} on their own; the sweep checks "
            f"{'the rest and ' * bool(unchecked)}the {exp.n_runs} runs, and computes the "
            "digest, before it runs one"
        )
    if args.out is not None and Path(args.out).is_dir():
        try:
            info = store.status(args.out)
        except (ParameterError, OSError, KeyError):
            info = None
        if info is None:
            print(f"{args.out} holds no sweep yet")
        elif not exp.expanded:
            same = info.get("name") == exp.name and info.get("runs_total") == exp.n_runs
            print(
                f"{args.out} holds {info['runs_done']} of {info['runs_total']} runs of a sweep "
                f"named {info.get('name')!r}; "
                + (
                    "running this file there resumes it if its runs are the same (the "
                    "digest is compared when the sweep starts)"
                    if same
                    else "running this one there would be refused"
                )
            )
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


#: Exit status of ``--status`` on a store with problems (as for any error).
EXIT_PROBLEMS = 2


def _status(args: argparse.Namespace) -> int:
    given = [o for o, x in (("FILE.toml", args.file), ("--out", args.out),
                            ("--dry-run", args.dry_run or None), ("--workers", args.workers),
                            ("--scheduler", args.scheduler), ("--threads", args.threads),
                            ("--chunk-size", args.chunk_size), ("--tls-ca-file", args.tls_ca_file),
                            ("--plugin", args.plugin)) if x is not None]  # fmt: skip
    if given:
        raise ParameterError(
            f"--status DIR reads a sweep folder and takes nothing else, got {', '.join(given)}"
        )
    folder = Path(args.status)
    if not folder.is_dir():
        raise ParameterError(f"--status {args.status!r}: no such folder")
    info = store.status(folder)
    print(store.format_status(info))
    if info["problems"]:  # printed above, one line each; a damaged store is not a success
        n = len(info["problems"])
        print(
            f"tacitarm: error: --status {args.status!r}: the store has {n} problem"
            f"{'s' * (n != 1)} (listed above); rerun the sweep with --out {args.status} to "
            "compute the damaged or missing runs again",
            file=sys.stderr,
            flush=True,
        )
        return EXIT_PROBLEMS
    return 0


def command(args: argparse.Namespace) -> int:
    """Run ``sweep``."""
    if args.status is not None:
        return _status(args)
    if args.file is None:
        raise ParameterError(
            "sweep needs an experiment FILE.toml (or --status DIR); see 'tacitarm sweep --help'"
        )
    for option, value in (("--workers", args.workers), ("--threads", args.threads),
                          ("--chunk-size", args.chunk_size)):  # fmt: skip
        positive_option(option, value)
    if args.workers is not None and args.scheduler is not None:
        raise ParameterError(
            "give --workers N (a LocalCluster here) or --scheduler ADDRESS (a running "
            "cluster), not both"
        )
    tls = (args.tls_ca_file, args.tls_cert, args.tls_key)
    if any(x is not None for x in tls) and args.scheduler is None and args.workers is None:
        raise ParameterError(
            "--tls-ca-file, --tls-cert and --tls-key secure a Dask cluster: give them with "
            "--scheduler tls://HOST:PORT or --workers N, not for a sweep on this machine"
        )
    security = None
    if any(x is not None for x in tls):
        if args.tls_ca_file is None or args.tls_cert is None:
            raise ParameterError(
                "mutual TLS needs --tls-ca-file (the cluster's CA) and --tls-cert (this "
                "client's certificate; --tls-key for its key if not in the same file)"
            )
        security = distributed.TLSFiles(args.tls_ca_file, args.tls_cert, args.tls_key)
    if args.scheduler is not None or args.workers is not None:
        # the address and the credentials, checked before anything is written
        try:
            distributed.cluster_security(args.scheduler, security, workers=args.workers)
        except ParameterError as exc:
            text = str(exc)
            raise ParameterError(f"--{text}" if text.startswith("scheduler ") else text) from None
    load_plugins(args.plugin or [], "--plugin")
    exp = load_experiment_file(args.file, expand=not args.dry_run)
    if args.dry_run:
        return _dry_run(exp, args)
    if args.plugin:
        # the workers import them too: they go with the experiment into the store
        exp = dataclasses.replace(exp, plugins=tuple(dict.fromkeys((*exp.plugins, *args.plugin))))
    if args.out is None:
        raise ParameterError(
            "sweep needs --out DIR, the folder of its store (the same --out resumes it)"
        )
    out = check_out_folder(args.out)
    try:
        summary = runner.run_sweep(
            exp,
            out,
            workers=args.workers,
            scheduler=args.scheduler,
            threads=args.threads,
            chunk_size=args.chunk_size,
            security=security,
        )
    except KeyboardInterrupt as exc:
        if args.workers is not None or args.scheduler is not None:
            # the process ends now: what Dask logs of the cut connections (a future never
            # retrieved, collected at exit) would only follow the one line
            distributed.quiet_dask_logging()
        exc.add_note(f"the stored runs are kept; rerun the same command to resume into {out}")
        raise
    print(summary)
    print(
        f"tables: {out / 'runs.parquet'}, {out / 'cycles.parquet'} "
        f"(tacitarm.sweeps.load({str(out)!r}))"
    )
    return 0
