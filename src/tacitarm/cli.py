"""The ``tacitarm`` command line."""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

from tacitarm._validation import ParameterError

log = logging.getLogger("tacitarm")


def _add_sim_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--engine", default="native", help="physics engine: native (default) or mujoco")
    p.add_argument(
        "--integrator",
        default="semi_implicit_euler",
        help="semi_implicit_euler (default) or rk4",
    )
    p.add_argument("--dt", type=float, default=1e-3, help="step [s] (default: 0.001)")
    p.add_argument(
        "--com", default="de_leva", help="centres of mass: de_leva (default) or mid-segment 'mid'"
    )


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="tacitarm",
        description="Tacit learning for redundant multijoint arms (Hayashibe & Shimoda 2014).",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress to stderr")
    sub = parser.add_subparsers(dest="command", required=True)

    rep = sub.add_parser("reproduce", help="reproduce a table of the paper")
    rep.add_argument("what", choices=["table1", "table2", "figures", "all"],
                     help="a table, the figures, or all of them with the report")  # fmt: skip
    rep.add_argument(
        "--format",
        choices=["text", "json", "csv"],
        default="text",
        help="what to print (default: text, the paper's layout)",
    )
    rep.add_argument(
        "--out",
        default="tacitarm-results",
        help="folder for the CSV (default: ./tacitarm-results)",
    )
    rep.add_argument(
        "--energy",
        default="abs_work",
        help="energy reading (default: abs_work; see tacitarm.metrics)",
    )
    rep.add_argument(
        "--intervals",
        type=int,
        default=50,
        help="table2: collocation intervals per cycle (default: 50)",
    )
    rep.add_argument(
        "--cost", default="abs_work", help="table2: abs_work (default) or torque_squared"
    )
    rep.add_argument("--tracking", default="hard", help="table2: hard (default) or weighted")
    _add_sim_options(rep)

    run = sub.add_parser("run", help="simulate a named scenario and save the result")
    run.add_argument("scenario", help="scenario name (see 'tacitarm scenarios')")
    run.add_argument("--duration", type=float, default=None, help="[s] (default: the preset's)")
    run.add_argument("--save", default=None, help="write the result to this .npz file")
    _add_sim_options(run)

    sub.add_parser("scenarios", help="list the named scenarios")

    anim = sub.add_parser("animate", help="animate the arm (GIF, or MP4 where ffmpeg exists)")
    src = anim.add_mutually_exclusive_group(required=True)
    src.add_argument("--result", help="a saved result (.npz)")
    src.add_argument("--scenario", help="a named scenario to simulate first")
    anim.add_argument("--out", default="arm.gif", help="output file, .gif or .mp4")
    anim.add_argument("--start", type=float, default=0.0, help="start time [s]")
    anim.add_argument("--stop", type=float, default=None, help="stop time [s] (default start+10)")
    anim.add_argument("--fps", type=int, default=20, help="frames per second")
    anim.add_argument("--speed", type=float, default=1.0, help="simulated seconds per second")
    return parser


class _Status:
    """A one-line status on stderr for steps that take more than a moment."""

    def __init__(self) -> None:
        self.t0 = time.perf_counter()
        self.shown = False

    def __call__(self, message: str) -> None:
        print(f"\r[{time.perf_counter() - self.t0:5.1f} s] {message:<60}", end="",
              file=sys.stderr, flush=True)  # fmt: skip
        self.shown = True

    def __enter__(self) -> _Status:
        return self

    def __exit__(self, *exc) -> None:
        self.done()

    def done(self) -> None:
        """End the status line (if one was shown)."""
        if self.shown:
            print(file=sys.stderr)
            self.shown = False


def _reproduce(args) -> int:
    if args.what == "table2":
        return _table2(args)
    if args.what in ("figures", "all"):
        return _figures(args, with_report=args.what == "all")
    from tacitarm.experiments.table1 import table1

    with _Status() as status:
        tab = table1(engine=args.engine, integrator=args.integrator, dt=args.dt, com=args.com,
                     energy=args.energy, progress=status)  # fmt: skip
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "table1.csv"
    csv_path.write_text(tab.to_csv())
    if args.format == "json":
        print(tab.to_json())
    elif args.format == "csv":
        print(tab.to_csv(), end="")
    else:
        print(tab.to_text())
        print(f"CSV written to {csv_path}")
    return 0


def _table2(args) -> int:
    try:
        from tacitarm.experiments.table2 import table2
        from tacitarm.optimal.periodic import OptimalControlSettings
    except ImportError as exc:
        raise ParameterError(
            f"table2 needs casadi ({exc}); install it with pip install 'tacitarm[optimal]'"
        ) from None
    settings = OptimalControlSettings(
        n_intervals=args.intervals, cost=args.cost, tracking=args.tracking
    )
    with _Status() as status:
        tab = table2(settings, com=args.com, progress=status)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "table2.json").write_text(tab.to_json())
    if args.format == "json":
        print(tab.to_json())
    else:
        print(tab.to_text())
        print(f"JSON written to {out / 'table2.json'}")
    return 0


def _figures(args, *, with_report: bool) -> int:
    try:
        from tacitarm.experiments.figures import make_figures, run_paper
    except ImportError as exc:
        raise ParameterError(
            f"figures need matplotlib ({exc}); install it with pip install 'tacitarm[plots]'"
        ) from None
    out = Path(args.out)
    with _Status() as status:
        runs = run_paper(engine=args.engine, com=args.com, progress=status)
        paths = make_figures(runs, out / "figures", formats=("png", "pdf"), progress=status)
        if with_report:
            tab1, t2_text, claims, report = _report(args, runs, paths, out, status)
    if not with_report:
        for name, ps in paths.items():
            print(f"{name}: " + ", ".join(str(p) for p in ps))
        return 0
    print(tab1.to_text())
    if t2_text:
        print(t2_text)
    print()
    for c in claims:
        print(f"[{'reproduced' if c.reproduced else 'NOT reproduced'}] {c.text}: {c.ours}")
    print(f"\nreport written to {report}; figures in {out / 'figures'}")
    return 0


def _report(args, runs, paths, out, status):
    """Tables 1 and 2, the claims and the HTML report for ``reproduce all``."""
    from tacitarm.experiments.claims import check_claims
    from tacitarm.experiments.report import write_report
    from tacitarm.experiments.table1 import table1

    status("Table 1")
    tab1 = table1(engine=args.engine, integrator=args.integrator, dt=args.dt, com=args.com,
                  energy=args.energy)  # fmt: skip
    (out / "table1.csv").write_text(tab1.to_csv())
    t2_text = None
    try:
        from tacitarm.experiments.table2 import table2
        from tacitarm.optimal.periodic import OptimalControlSettings
    except ImportError:
        log.warning("casadi is not installed: Table 2 is left out of the report")
    else:
        oc = OptimalControlSettings(n_intervals=args.intervals, cost=args.cost,
                                    tracking=args.tracking)  # fmt: skip
        tab2 = table2(oc, com=args.com, progress=status)
        (out / "table2.json").write_text(tab2.to_json())
        t2_text = tab2.to_text()
    status("claims and report")
    claims = check_claims(runs.metrics, [m for _, m in runs.directions])
    report = write_report(out / "report.html", table1_text=tab1.to_text(), table2_text=t2_text,
                          figures=paths, claims=claims, settings=tab1.settings)  # fmt: skip
    return tab1, t2_text, claims, report


def _animate(args) -> int:
    try:
        from tacitarm.plots.animation import animate_arm
    except ImportError as exc:
        raise ParameterError(
            f"animate needs matplotlib ({exc}); install it with pip install 'tacitarm[plots]'"
        ) from None
    from tacitarm.simulation.result import SimulationResult

    with _Status() as status:
        if args.result:
            res = SimulationResult.load(args.result)
        else:
            from tacitarm.experiments.presets import scenario

            status(f"simulating {args.scenario}")
            res = scenario(args.scenario).run()
        status(f"writing {args.out}")
        path = animate_arm(res, args.out, start=args.start, stop=args.stop, fps=args.fps,
                           speed=args.speed)  # fmt: skip
    print(f"animation written to {path}")
    return 0


def _run(args) -> int:
    from tacitarm.experiments.presets import scenario
    from tacitarm.metrics.cycles import cycle_metrics

    sc = scenario(args.scenario, com=args.com)
    kw = {"engine": args.engine, "integrator": args.integrator, "dt": args.dt}
    if args.duration is not None:
        kw["duration"] = args.duration
    res = sc.run(**kw)
    m = cycle_metrics(res)
    print(
        f"{sc.name}: {len(m)} cycles; last cycle error {m.error_rms[-1]:.4f} m, "
        f"energy {m.energy[-1]:.2f} J"
    )
    if args.save:
        path = res.save(args.save)
        print(f"result saved to {path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``tacitarm`` command."""
    args = _parser().parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        if args.command == "reproduce":
            return _reproduce(args)
        if args.command == "run":
            return _run(args)
        if args.command == "animate":
            return _animate(args)
        from tacitarm.experiments.presets import scenario_names

        for name in scenario_names():
            print(name)
        return 0
    except ParameterError as exc:
        print(f"tacitarm: error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # the optimiser's failures (OptimalControlError)
        print(f"tacitarm: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"tacitarm: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
