"""What every command shares: the parser, its options, the checks made before any work.

The values the options offer (engines, integrators, controllers, centres of
mass, energy readings, ...) and the reaching cycle the checks hold a step or
a duration to are the library's own (:mod:`tacitarm.paper`,
:mod:`tacitarm.engines`, ...), never copies.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import tempfile
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tacitarm._validation import ParameterError, whole_steps
from tacitarm.controllers import CONTROLLERS
from tacitarm.engines import ENGINES, engine_names, engine_options
from tacitarm.metrics.cycles import ENERGY_READINGS
from tacitarm.optimal.periodic import COSTS, TRACKING, OptimalControlSettings
from tacitarm.paper import COM_CHOICES, PAPER_DURATION, paper_task
from tacitarm.reporting import reproduce
from tacitarm.simulation.batch import INTEGRATORS

#: The paper's reaching cycle [s] (eq. 3), from its task: a step or a run length divides it.
CYCLE_S = paper_task().period
#: The engine every simulation defaults to: tacitarm's own.
DEFAULT_ENGINE = "native"


class UsageError(Exception):
    """A command line that argparse rejects."""


class Parser(argparse.ArgumentParser):
    """argparse, with its errors raised (``main`` prints them as one line).

    Abbreviated options are off: ``--format`` must not pass for ``--formats``.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message: str):  # type: ignore[override]
        raise UsageError(f"{message} (see '{self.prog} --help')")


# --- options -------------------------------------------------------------------------------
def whole_number(text: str) -> int:
    """An argparse type: a whole number, written ``50`` or ``1e3``.

    Parameters
    ----------
    text : str
        The value given.

    Returns
    -------
    int

    Raises
    ------
    argparse.ArgumentTypeError
        For anything but a whole number (argparse names the option).
    """
    try:
        return int(text)
    except ValueError:
        pass
    try:
        x = float(text)
    except ValueError:
        x = math.nan
    if not math.isfinite(x) or x != math.floor(x):
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}")
    return int(x)


def add_out(p: argparse.ArgumentParser, what: str) -> None:
    """``--out DIR``, default ``./tacitarm-results``."""
    p.add_argument(
        "--out",
        default="tacitarm-results",
        metavar="DIR",
        help=f"folder for {what} (default: ./tacitarm-results)",
    )


def add_format(p: argparse.ArgumentParser, choices: Sequence[str], what: str = "") -> None:
    """``--format`` of what a command prints."""
    p.add_argument(
        "--format",
        choices=tuple(choices),
        default=choices[0],
        help=what or f"what to print (default: {choices[0]})",
    )


def add_engine(g: Any, *, plugins: bool = False) -> None:
    """``--engine``, of the registered engines (:func:`tacitarm.engines.engine_names`).

    With ``plugins`` (a command with ``--plugin``) the name is checked by
    :func:`check_engine` once the ``--plugin`` modules are imported, so that
    a plugin's engine is a choice too; otherwise argparse checks it.
    """
    names = engine_names()
    choices = (DEFAULT_ENGINE, *(n for n in names if n != DEFAULT_ENGINE))  # the default first
    if plugins:
        g.add_argument(
            "--engine",
            default=DEFAULT_ENGINE,
            metavar="NAME",
            help=f"physics engine: {', '.join(choices)}, or one that a --plugin module "
            f"registers (default: {DEFAULT_ENGINE})",
        )
        return
    g.add_argument(
        "--engine",
        choices=choices,
        default=DEFAULT_ENGINE,
        help=f"physics engine (default: {DEFAULT_ENGINE})",
    )


def check_engine(name: str, option: str = "--engine") -> str:
    """``name`` if the engine registry holds it (after ``--plugin``), else a clear error.

    Raises
    ------
    ParameterError
        Naming ``option``, the value and the registered engines.
    """
    return ENGINES.get(name, option).name


def add_engine_option(g: Any) -> None:
    """``--engine-option KEY=VALUE`` (repeatable): an option of the engine's schema."""
    with_options = [n for n in engine_names() if ENGINES.get(n).keys]
    examples = "; ".join(f"{n}: {', '.join(ENGINES.get(n).keys)}" for n in with_options)
    g.add_argument(
        "--engine-option",
        action="append",
        default=None,
        metavar="KEY=VALUE",
        help="an option of the engine, VALUE a TOML scalar or a number (repeatable; "
        f"{examples or 'no engine takes options'})",
    )


def _option_value(text: str) -> Any:
    """``VALUE`` of ``--engine-option KEY=VALUE``: a TOML scalar, a number, else the text."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        pass
    try:
        return float(text)  # numbers TOML spells otherwise (.5, 1.e-3)
    except ValueError:
        return text  # a bare word: stepper=quick


def parse_engine_options(
    items: Sequence[str] | None, engine: str, option: str = "--engine-option"
) -> dict[str, Any]:
    """The ``--engine-option KEY=VALUE`` items as a table, each checked by the engine's schema.

    Returns
    -------
    dict
        The options as given (their values canonical), ``{}`` for none; a key
        given twice takes its last value.

    Raises
    ------
    ParameterError
        Naming the option as given: one without ``=``, an unknown key (with
        the engine's keys), a value out of its bounds.
    """
    out: dict[str, Any] = {}
    for item in items or ():
        key, eq, text = item.partition("=")
        key = key.strip()
        if not eq or not key:
            raise ParameterError(
                f"{option} {item!r}: give KEY=VALUE, for example {option} stepper=quick"
            )
        value = _option_value(text.strip())
        try:
            checked = engine_options(engine, {key: value}, "engine_options")
        except ParameterError as exc:
            raise ParameterError(f"{option} {item!r}: {exc}") from None
        out[key] = checked[key]
    return out


def add_controller(g: Any, what: str) -> None:
    """``--controller NAME``: of the registry :data:`tacitarm.controllers.CONTROLLERS`.

    The name is checked by :func:`check_controller` once the ``--plugin``
    modules are imported, so that a plugin's controller is a choice too.
    """
    names = ", ".join(CONTROLLERS.names())
    g.add_argument(
        "--controller",
        default=None,
        metavar="NAME",
        help=f"{what}: {names}, or one that a --plugin module registers",
    )


def check_controller(name: str, option: str = "--controller") -> str:
    """``name`` if the controller registry holds it (after ``--plugin``), else a clear error.

    Raises
    ------
    ParameterError
        Naming ``option``, the value and the registered controllers.
    """
    return CONTROLLERS.get(name, option).name


def add_sim_options(
    p: argparse.ArgumentParser, *, energy: bool = True, plugins: bool = False
) -> None:
    """The simulation group: engine, integrator, step, centres of mass (and energy reading).

    With ``plugins`` (a command with ``--plugin``) ``--engine`` is checked after
    the plugins load (:func:`check_engine`) and ``--engine-option`` is offered.
    """
    g = p.add_argument_group("simulation")
    add_engine(g, plugins=plugins)
    if plugins:
        add_engine_option(g)
    g.add_argument(
        "--integrator",
        choices=INTEGRATORS,
        default=INTEGRATORS[0],
        help=f"integrator (default: {INTEGRATORS[0]})",
    )
    g.add_argument(
        "--dt",
        type=float,
        default=1e-3,
        metavar="S",
        help=f"step [s], > 0, dividing the {CYCLE_S:g} s cycle into whole steps (default: 0.001)",
    )
    g.add_argument(
        "--com",
        choices=COM_CHOICES,
        default=COM_CHOICES[0],
        help="centres of mass: De Leva's (default) or mid-segment",
    )
    if energy:
        g.add_argument(
            "--energy",
            choices=ENERGY_READINGS,
            default="abs_work",
            help="energy reading of the metrics: "
            + ", ".join(ENERGY_READINGS)
            + " (default: abs_work; see tacitarm.metrics.cycles)",
        )


def add_table2_options(
    p: argparse.ArgumentParser, title: str = "Table 2 (model-based optimal control)"
) -> None:
    """The optimiser's settings of Table 2 (read back by :func:`optimal_settings`)."""
    g = p.add_argument_group(title)
    g.add_argument(
        "--intervals",
        type=whole_number,
        default=50,
        metavar="N",
        help=f"collocation intervals per cycle, {reproduce.MIN_INTERVALS} to "
        f"{reproduce.MAX_INTERVALS} (default: 50, the paper's)",
    )
    g.add_argument(
        "--cost",
        choices=COSTS,
        default=COSTS[0],
        help=f"the optimiser's cost (default: {COSTS[0]})",
    )
    g.add_argument(
        "--tracking",
        choices=TRACKING,
        default=TRACKING[0],
        help=f"how the endpoint is held on the target (default: {TRACKING[0]})",
    )


def optimal_settings(args: argparse.Namespace, *, need_casadi: bool) -> OptimalControlSettings:
    """Check ``--intervals`` (and casadi, where needed); the optimiser's settings."""
    lo, hi = reproduce.MIN_INTERVALS, reproduce.MAX_INTERVALS
    if not lo <= args.intervals <= hi:
        raise ParameterError(
            f"--intervals {args.intervals}: must be from {lo} to {hi} collocation intervals "
            f"per cycle (default 50, the paper's; beyond {hi} a solve takes many minutes and "
            "gains no accuracy)"
        )
    missing = reproduce.casadi_missing()
    if missing is not None and need_casadi:
        raise ParameterError(
            f"table2 needs casadi ({missing}); install it with pip install 'tacitarm[optimal]'"
        )
    return OptimalControlSettings(
        n_intervals=args.intervals, cost=args.cost, tracking=args.tracking
    )


def add_formats(p: argparse.ArgumentParser, default: str, note: str = "") -> None:
    """``--formats LIST`` of figure formats."""
    formats = ", ".join(reproduce.FIGURE_FORMATS) or "(matplotlib is not installed)"
    p.add_argument(
        "--formats",
        default=default,
        metavar="LIST",
        help=f"comma-separated figure formats, of {formats} (default: {default}){note}",
    )


def add_duration(p: argparse.ArgumentParser, help_: str | None = None) -> None:
    """``--duration S``, default the paper's 70 s."""
    p.add_argument(
        "--duration",
        type=float,
        default=PAPER_DURATION,
        metavar="S",
        help=help_ or f"run length [s] (default: {PAPER_DURATION:g})",
    )


def add_load(p: argparse.ArgumentParser, default: float) -> None:
    """``--load KG``."""
    p.add_argument(
        "--load",
        type=float,
        default=default,
        metavar="KG",
        help=f"hand load [kg] (default: {default:g})",
    )


def add_threads(p: Any, help_: str = "numba threads (default: all cores)") -> None:
    """``--threads N``."""
    p.add_argument("--threads", type=int, default=None, metavar="N", help=help_)


# --- negative numbers ----------------------------------------------------------------------
def value_options(parser: argparse.ArgumentParser) -> set[str]:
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


def is_negative_number(token: str) -> bool:
    """Whether ``token`` reads as a negative number (``-5``, ``-1e-3``)."""
    if not token.startswith("-") or len(token) < 2:
        return False
    try:
        float(token)
    except ValueError:
        return False
    return True


def join_negative_values(argv: Sequence[str], options: set[str]) -> list[str]:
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
        if tok in options and i + 1 < len(argv) and is_negative_number(argv[i + 1]):
            out.append(f"{tok}={argv[i + 1]}")
            i += 2
            continue
        out.append(tok)
        i += 1
    return out


# --- checks made before any work -------------------------------------------------------------
def check_dt(dt: float) -> float:
    """``--dt`` [s]: > 0, finite, a whole number (>= 2) of steps per reaching cycle."""
    if not math.isfinite(dt) or dt <= 0.0:
        raise ParameterError(f"--dt {dt!r}: the step dt [s] must be > 0 and finite")
    period = CYCLE_S
    if whole_steps(period, dt, minimum=2) is None:
        raise ParameterError(
            f"--dt {dt!r}: the {period:g} s reaching cycle must be a whole number (>= 2) of "
            f"steps of dt [s], got {period:g} / {dt!r} = {period / dt:.6g} steps "
            "(for example 0.001, 0.0005 or 0.002)"
        )
    return dt


def _nearest_existing(path: Path) -> Path:
    """``path`` or its nearest ancestor that exists (a link counts, broken or not)."""
    p = Path(os.path.abspath(path))
    while not os.path.lexists(p) and p != p.parent:
        p = p.parent
    return p


def _check_can_write(option: str, given: str, target: Path, *, folder: bool) -> None:
    """Refuse, before any work, a target that could not be written.

    The folders missing up to ``target`` must be possible to make and a
    file possible to write in the deepest that exists: a temporary file is
    made there and removed at once, which asks the operating system itself
    (a read-only file system, a folder without write permission, ``/proc``).

    Parameters
    ----------
    option : str
        The option, for the message (``--out``, ``--save``).
    given : str
        Its value as given.
    target : Path
        The folder (``folder=True``) or the file to be written.
    folder : bool
        Whether ``target`` is a folder that is written into.
    """
    start = target if folder else target.parent
    anchor = _nearest_existing(start)
    if not os.path.isdir(anchor):
        raise ParameterError(
            f"{option} {given!r}: {str(anchor)!r} is not a folder, so nothing can be written "
            "below it"
        )
    try:
        name_max = os.pathconf(anchor, "PC_NAME_MAX")
    except (OSError, ValueError):
        name_max = 255
    missing = Path(os.path.abspath(start)).relative_to(anchor).parts
    names = [*missing] + ([] if folder else [target.name])
    # a file is first written as .NAME.tmp-XXXXXXXX.SUFFIX beside its final name
    long = [n for n in names if len(os.fsencode(n)) + (16 if n == names[-1] else 0) > name_max]
    if long:
        raise ParameterError(
            f"{option} {given!r}: the name {long[0][:40]!r}... is longer than the "
            f"{name_max} bytes a name may have here"
        )
    try:
        fd, probe = tempfile.mkstemp(prefix=".tacitarm-probe-", dir=anchor)
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        raise ParameterError(
            f"{option} {given!r}: cannot write in {str(anchor)!r} ({why}); give a folder "
            "you can write to"
        ) from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(probe)


def check_out_folder(out: str, option: str = "--out") -> Path:
    """``--out``: a folder, or nothing yet, that can be made and written into.

    Parameters
    ----------
    out : str
        The value given.
    option : str
        The option, for the messages.

    Returns
    -------
    Path
        The folder (not made yet).

    Raises
    ------
    ParameterError
        For an empty value, an existing file, a folder below a file, or one
        that cannot be made or written into (a read-only file system, no
        permission, a name too long).
    """
    if not out:
        raise ParameterError(f"{option} '': give a folder ('.' for this one)")
    path = Path(out)
    # os.path's tests, which answer False for a name too long instead of raising
    if os.path.exists(path) and not os.path.isdir(path):
        raise ParameterError(f"{option} {out!r} is an existing file; {option} must be a folder")
    _check_can_write(option, out, path, folder=True)
    return path


def check_out_file(out: str, option: str) -> Path:
    """An option naming a file to write: a file name, not a folder, that can be written.

    Parameters
    ----------
    out : str
        The value given.
    option : str
        The option, for the messages (``--save``, ``--out``).

    Returns
    -------
    Path
        The file (its folders not made yet).

    Raises
    ------
    ParameterError
        For an empty value, a folder, a name ending in a separator, or a
        file that cannot be written (see :func:`check_out_folder`).
    """
    if not out:
        raise ParameterError(f"{option} '': give a file name")
    path = Path(out)
    if os.path.isdir(path) or out.endswith(("/", os.sep)):
        raise ParameterError(f"{option} {out!r} is a folder; {option} must name a file")
    if os.path.exists(path.parent) and not os.path.isdir(path.parent):
        raise ParameterError(f"{option} {out!r}: {str(path.parent)!r} is a file, not a folder")
    _check_can_write(option, out, path, folder=False)
    return path


def require_figures() -> None:
    """Refuse a command that draws figures where matplotlib is missing."""
    if reproduce.PLOTS_MISSING is not None:
        raise ParameterError(
            f"figures need matplotlib ({reproduce.PLOTS_MISSING}); install it with pip "
            "install 'tacitarm[plots]'"
        )


def parse_formats(text: str, *, need_png: bool = False) -> tuple[str, ...]:
    """``--formats LIST``: comma-separated, each of the figure formats."""
    allowed = reproduce.FIGURE_FORMATS
    items = tuple(dict.fromkeys(x.strip() for x in text.split(",") if x.strip()))
    bad = [x for x in items if x not in allowed]
    if bad or not items:
        raise ParameterError(
            f"--formats {text!r}: each format must be one of {list(allowed)}, "
            f"comma-separated, got {bad or 'none'}"
        )
    if need_png and "png" not in items:
        items = ("png", *items)
    return items


def positive_option(option: str, value: int | None) -> None:
    """An optional count that must be >= 1."""
    if value is not None and value < 1:
        raise ParameterError(f"{option} must be >= 1, got {value}")


def check_seed(seed: int) -> None:
    """``--seed``: >= 0."""
    if seed < 0:
        raise ParameterError(f"--seed must be >= 0, got {seed}")


def check_cycles(value: float) -> float:
    """``--duration`` [s] of the studies: > 0, finite, a whole number of reaching cycles."""
    if not (math.isfinite(value) and value > 0.0):
        raise ParameterError(f"--duration must be > 0 [s] and finite, got {value!r}")
    if whole_steps(value, CYCLE_S) is None:
        raise ParameterError(
            f"--duration must be a whole number of {CYCLE_S:g} s cycles [s], got {value!r}"
        )
    return value


def check_load(value: float) -> float:
    """``--load`` [kg]: >= 0 and finite."""
    if not (math.isfinite(value) and value >= 0.0):
        raise ParameterError(f"--load must be >= 0 [kg] and finite, got {value!r}")
    return value


def add_plugin_option(p: argparse.ArgumentParser) -> None:
    """``--plugin MODULE`` (repeatable): modules that register a user's own parts."""
    p.add_argument(
        "--plugin",
        action="append",
        default=None,
        metavar="MODULE",
        help="import MODULE first, to register your own controllers, tasks, fields or engines "
        "(repeatable; an experiment file can name them under [plugins] modules)",
    )


def sim_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """Engine, integrator and step of the simulation options."""
    return {"engine": args.engine, "integrator": args.integrator, "dt": args.dt}
