"""The ``tacitarm`` command line: it parses, calls the library, and prints.

Every subcommand accepts only the options it uses; every error is one line
``tacitarm: error: ...`` on stderr with exit status 2, Ctrl-C ends with
``tacitarm: interrupted`` and status 130, and SIGTERM (``kill``, a batch
system's time limit) is handled as Ctrl-C is, ending with ``tacitarm:
terminated`` and status 143 (128 + SIGTERM). Every file is written under a
temporary name beside its final one and renamed when complete
(:mod:`tacitarm._io`), so an interrupted command leaves no truncated file.

The work itself is the library's: :mod:`tacitarm.reporting.reproduce` for
``reproduce``, :mod:`tacitarm.sweeps` for ``sweep``,
:mod:`tacitarm.reporting.atlas` for ``atlas``. One module here per command
(:mod:`.run`, :mod:`.sweep`, :mod:`.reproduce` with :mod:`.studies`,
:mod:`.atlas`, :mod:`.animate`, :mod:`.scenarios`) adds its parser and runs
it; :mod:`._parser` holds what they share.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import select
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from typing import Any

from tacitarm._validation import ParameterError
from tacitarm._version import __version__
from tacitarm.cli import animate, atlas, reproduce, run, scenarios, sweep
from tacitarm.cli._parser import Parser, UsageError, join_negative_values, value_options

__all__ = [
    "EXIT_BROKEN_PIPE",
    "EXIT_ERROR",
    "EXIT_INTERRUPTED",
    "EXIT_TERMINATED",
    "Terminated",
    "build_parser",
    "main",
]

log = logging.getLogger("tacitarm")

EXIT_ERROR = 2
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, as a shell reports a tool killed by a closed pipe
EXIT_TERMINATED = 143  # 128 + SIGTERM


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived: raised in the main thread, so that it unwinds as Ctrl-C does.

    A subclass of :class:`KeyboardInterrupt`, so that whatever cleans up
    after an interrupt (temporary files removed, a sweep's store kept and
    unlocked, a partial ``reproduce all`` naming what it did not write)
    does the same after a SIGTERM.
    """


@contextlib.contextmanager
def _sigterm_raises() -> Iterator[list[bool]]:
    """While the command runs, SIGTERM raises :class:`Terminated` (once; later ones wait).

    Yields a one-item list, set to ``True`` once SIGTERM arrived: an
    interrupt that reaches :func:`main` as a plain KeyboardInterrupt (IPOPT
    turns the signal into a stop of its own) is then still reported as a
    termination. The previous handler is put back afterwards.
    """
    seen = [False]
    if threading.current_thread() is not threading.main_thread():
        yield seen
        return

    def handler(signum: int, frame: Any) -> None:
        if seen[0]:  # a second SIGTERM during the clean-up: let the clean-up finish
            return
        seen[0] = True
        raise Terminated

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield seen
    finally:
        signal.signal(signal.SIGTERM, previous)


def build_parser() -> argparse.ArgumentParser:
    """The whole command line: ``tacitarm COMMAND ...``."""
    parser = Parser(
        prog="tacitarm",
        description="Tacit learning for redundant multijoint arms (Hayashibe & Shimoda 2014).",
    )
    parser.add_argument("--version", action="version", version=f"tacitarm {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress to stderr")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    reproduce.add_parser(sub)
    run.add_parser(sub)
    scenarios.add_parser(sub)
    sweep.add_parser(sub)
    atlas.add_parser(sub)
    animate.add_parser(sub)
    return parser


def _dispatch(args: argparse.Namespace) -> int:
    # looked up at each call, so that a test can replace a command
    return {
        "reproduce": reproduce.command,
        "run": run.command,
        "scenarios": scenarios.command,
        "animate": animate.command,
        "sweep": sweep.command,
        "atlas": atlas.command,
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
    stderr), 130 when interrupted (Ctrl-C), 143 when terminated (SIGTERM,
    handled as Ctrl-C is: temporary files removed, one line), 141 quietly
    when the reader of its output went away (``| head``; a sweep still
    finishes its store).

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments after ``tacitarm`` (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    with _sigterm_raises() as terminated:
        return _main(argv, terminated)


def _main(argv: list[str], terminated: list[bool]) -> int:
    verbose = "-v" in argv or "--verbose" in argv
    try:
        parser = build_parser()
        args = parser.parse_args(join_negative_values(argv, value_options(parser)))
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
        try:
            return _dispatch(args)
        except Exception:
            if terminated[0]:
                # an error that SIGTERM caused, where a library turned its interrupt into a
                # failure of its own (IPOPT's NonIpopt_Exception_Thrown): a termination
                raise Terminated from None
            raise
    except SystemExit as exc:  # --help and --version
        return exc.code if isinstance(exc.code, int) else 0
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (Terminated, or an interrupt after it)
        if isinstance(exc, Terminated) or terminated[0]:
            print(f"tacitarm: terminated{_notes(exc)}", file=sys.stderr, flush=True)
            return EXIT_TERMINATED
        print(f"tacitarm: interrupted{_notes(exc)}", file=sys.stderr, flush=True)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # the reader of the output went away (``| head``): stop quietly, as other tools do;
        # stdout goes to /dev/null so that Python's flush at exit does not fail again
        with contextlib.suppress(OSError, ValueError):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            # stderr too, when its reader is gone as well (``2>&1 | head``): a flush of it at
            # exit must not fail either (a pipe without a reader polls as an error)
            gone = False
            try:
                sys.stderr.flush()
                if hasattr(select, "poll"):
                    poller = select.poll()
                    poller.register(sys.stderr.fileno(), select.POLLOUT)
                    gone = any(ev & (select.POLLERR | select.POLLHUP) for _, ev in poller.poll(0))
            except (OSError, ValueError):
                gone = True
            if gone:
                os.dup2(devnull, sys.stderr.fileno())
        return EXIT_BROKEN_PIPE
    except UsageError as exc:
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
