"""One progress reporter: a tqdm bar on a terminal, plain lines otherwise, a callback, or nothing.

:class:`Progress` is what the command line shows while a long computation
runs, and what a script can hand to any ``progress=`` argument of the
library. It is advanced in one of three ways:

* called with a message at the start of each step (``progress("run 3/9")``),
  as the experiments' ``progress=`` callbacks are: a bar whose description is
  the step, or one line per step, ``[  12.3 s] [3/9] run 3/9``;
* :meth:`Progress.update` with a count of units done (runs of a sweep): a bar,
  or a line every ``interval`` seconds with the rate and the time left;
* :meth:`Progress.frames` with frames written of an animation.

:meth:`Progress.note` says how the current step is going (an optimiser's
iteration) without counting a step: the bar's postfix, or a line at most
every :attr:`Progress.NOTE_INTERVAL_S` seconds.

Off a terminal it never writes a carriage return. It imports only the
standard library (tqdm, a core dependency, lazily, when a bar is drawn).
"""

from __future__ import annotations

import logging
import math
import os
import sys
import time
from collections.abc import Callable
from typing import Any, TextIO

__all__ = ["MODES", "Progress", "format_duration"]

log = logging.getLogger("tacitarm")

#: The named modes; ``"auto"`` is a bar on a terminal and lines elsewhere.
MODES = ("auto", "bar", "lines", "off")


def format_duration(seconds: float) -> str:
    """A duration [s] as people read it: ``"42 s"``, ``"7 min"``, ``"1.5 h"``.

    Parameters
    ----------
    seconds : float
        The duration [s], >= 0.

    Returns
    -------
    str
        Whole seconds below 90 s, whole minutes below 90 min, else hours to 0.1 h.
    """
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def _mode(mode: Any) -> str:
    if callable(mode):
        return "callback"
    if mode is None or mode is True or mode == "auto":
        return "auto"
    if mode is False or mode in ("off", "none"):
        return "off"
    if mode in ("bar", "lines"):
        return mode
    raise ValueError(
        "progress must be None, True, False, 'auto', 'bar', 'lines', 'off' or a "
        f"callable, got {mode!r}"
    )


class Progress:
    """What is running and how far, on a stream (stderr by default).

    Parameters
    ----------
    total : int, optional
        Steps (or units, for :meth:`update`) in all; ``None`` where unknown
        (the lines then show no ``[k/N]``).
    mode : None, bool, str or callable
        ``None``, ``True`` or ``"auto"``: a tqdm bar when ``stream`` is a
        terminal, else plain lines; ``"bar"``; ``"lines"``; ``False``,
        ``"off"`` or ``"none"``: nothing; or a callable, called with each
        step's message (a call of the reporter) or with ``(done, total)``
        (:meth:`update`).
    stream : file-like, optional
        Where the bar and the lines go (default: ``sys.stderr``, looked up
        when the reporter is made).
    unit : str
        What :meth:`update` counts, singular (``"run"``); the bar's unit.
    label : str
        A prefix of the lines of :meth:`update` (``"sweep x: 5/10 runs"``) and
        the bar's first description.
    initial : int
        Units already done before this reporter starts (a resumed sweep), >= 0.
    interval : float
        Least time between two lines of :meth:`update` [s], >= 0.
    leave : bool
        Whether the bar stays on the terminal once closed.
    closed_ok : bool
        Whether a stream that fails (its reader gone: a closed pipe) only
        turns the reporter off; by default the error is raised.

    Raises
    ------
    ValueError
        For a ``mode`` that is none of the above.
    """

    #: Least time between two notes written as lines [s] (a bar shows each one).
    NOTE_INTERVAL_S = 5.0

    def __init__(
        self,
        total: int | None = None,
        *,
        mode: Any = None,
        stream: TextIO | None = None,
        unit: str = "step",
        label: str = "",
        initial: int = 0,
        interval: float = 0.0,
        leave: bool = False,
        closed_ok: bool = False,
    ) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.total = total
        self.unit = unit
        self.label = label
        self.initial = self.done = initial
        self.count = 0
        self.interval = interval
        self.leave = leave
        self.closed_ok = closed_ok
        self.callback: Callable[..., Any] | None = mode if callable(mode) else None
        self.mode = _mode(mode)
        if self.mode == "auto":
            isatty = getattr(self.stream, "isatty", None)
            self.mode = "bar" if isatty is not None and isatty() else "lines"
        self.bar: Any = None
        self._units = False  # whether the bar counts units of update() (never filled at close)
        self._tenth = -1
        self.t0 = time.perf_counter()
        self._last = self.t0
        self._noted: float | None = None  # when the last note was written as a line

    @property
    def tty(self) -> bool:
        """Whether a bar is drawn (rather than lines, a callback or nothing)."""
        return self.mode == "bar"

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        self.close(complete=exc_type is None)

    # --- writing --------------------------------------------------------------------------
    def _failed(self, exc: BaseException) -> None:
        if not self.closed_ok:
            raise exc
        log.debug("progress stream closed; no more progress", exc_info=True)
        self.bar, self.mode = None, "off"

    def _write(self, text: str) -> None:
        try:
            self.stream.write(text + "\n")
            self.stream.flush()
        except (OSError, ValueError) as exc:
            self._failed(exc)

    def _make_bar(self, total: int | None, unit: str, desc: str, initial: int = 0) -> Any:
        try:
            from tqdm import tqdm
        except ImportError:  # plain lines instead
            self.mode = "lines"
            return None
        try:  # a terminal that reports no size (some ptys) gets 80 x 24
            size = os.get_terminal_size(self.stream.fileno())
            width, height = size.columns, size.lines
        except (AttributeError, OSError, ValueError):
            width = height = 0
        return tqdm(
            total=total,
            initial=initial,
            desc=desc,
            file=self.stream,
            unit=unit,
            leave=self.leave,
            dynamic_ncols=width > 0,
            ncols=None if width > 0 else 80,
            nrows=None if height > 0 else 24,
            smoothing=0.1,
        )

    def _elapsed(self) -> str:
        return f"[{time.perf_counter() - self.t0:6.1f} s]"

    # --- steps ------------------------------------------------------------------------------
    def __call__(self, message: str) -> None:
        """A step starts: ``message`` says what it is.

        Parameters
        ----------
        message : str
            One line, such as ``"run 3/9: tacit at 0.5 kg"``.
        """
        self.count += 1
        self._noted = None  # the first note of a step is written at once
        if self.mode == "callback":
            assert self.callback is not None
            self.callback(message)
            return
        if self.mode == "bar":
            try:
                if self.bar is None:
                    self.bar = self._make_bar(self.total, self.unit, message)
                if self.bar is not None:
                    self.bar.set_description_str(message, refresh=False)
                    self.bar.set_postfix_str("", refresh=False)
                    self.bar.update(self.count - 1 - self.bar.n)
                    self.bar.refresh()
                    return
            except (OSError, ValueError) as exc:
                self._failed(exc)
                return
        if self.mode == "lines":
            where = f"[{self.count}/{self.total}] " if self.total else ""
            self._write(f"{self._elapsed()} {where}{message}")

    def note(self, message: str) -> None:
        """How the current step is going (an optimiser's iteration); no step is counted.

        A bar shows it after the step's description; as lines, one line
        ``[  12.3 s]   message`` is written at once in each step and then at
        most every :attr:`NOTE_INTERVAL_S` seconds; a callback is called with
        it (as with a step's message); off, nothing.

        Parameters
        ----------
        message : str
            One short line, such as ``"IPOPT iteration 12 (at most 1000), 40 s"``.
        """
        if self.mode == "callback":
            assert self.callback is not None
            self.callback(message)
            return
        if self.mode == "bar":
            try:
                if self.bar is None:
                    self.bar = self._make_bar(self.total, self.unit, self.label)
                if self.bar is not None:
                    self.bar.set_postfix_str(message, refresh=True)
                    return
            except (OSError, ValueError) as exc:
                self._failed(exc)
                return
        if self.mode == "lines":
            now = time.perf_counter()
            if self._noted is None or now - self._noted >= self.NOTE_INTERVAL_S:
                self._noted = now
                self._write(f"{self._elapsed()}   {message}")

    # --- counts -----------------------------------------------------------------------------
    def update(self, n: int = 1) -> None:
        """``n`` more units are done.

        Parameters
        ----------
        n : int
            Units done since the last call, >= 0.
        """
        self.done += n
        self._units = True
        if self.mode == "callback":
            assert self.callback is not None
            self.callback(self.done, self.total)
        elif self.mode == "bar":
            try:
                if self.bar is None:
                    self.bar = self._make_bar(self.total, self.unit, self.label, self.initial)
                    if self.bar is not None:
                        self.bar.update(self.done - self.initial)
                else:
                    self.bar.update(n)
            except (OSError, ValueError) as exc:
                self._failed(exc)
        if self.mode == "lines":
            now = time.perf_counter()
            if now - self._last >= self.interval:
                self._last = now
                self._write(self._prefixed(self.state(now)))

    def start(self) -> None:
        """Show the reporter before the first unit: a bar at ``initial``, or the resume line."""
        self._units = True
        if self.mode == "bar" and self.bar is None:
            try:
                self.bar = self._make_bar(self.total, self.unit, self.label, self.initial)
            except (OSError, ValueError) as exc:
                self._failed(exc)
        elif self.mode == "lines" and self.initial:
            self._write(
                self._prefixed(
                    f"resuming: {self.initial} of {self.total} {self.unit}s already done"
                )
            )

    def _prefixed(self, text: str) -> str:
        return f"{self.label}: {text}" if self.label else text

    def state(self, now: float | None = None) -> str:
        """How far the units are: ``"5/10 runs (50 %), 2.1 runs/s, about 2 s left"``.

        Parameters
        ----------
        now : float, optional
            The time of :func:`time.perf_counter` to measure against [s] (default: now).
        """
        now = time.perf_counter() if now is None else now
        ran = self.done - self.initial
        rate = ran / max(now - self.t0, 1e-9)
        total = self.done if self.total is None else self.total
        pct = 100.0 * self.done / total if total else 100.0
        left = (total - self.done) / rate if rate > 0 else math.inf
        eta = f"about {format_duration(left)} left" if math.isfinite(left) else "time left unknown"
        units = f"{self.unit}s"
        return f"{self.done}/{total} {units} ({pct:.0f} %), {rate:.3g} {units}/s, {eta}"

    # --- frames -----------------------------------------------------------------------------
    def frames(self, done: int, total: int) -> None:
        """``done`` of ``total`` frames are written (a bar, or a line every tenth).

        Parameters
        ----------
        done, total : int
            Frames written so far and in all.
        """
        if self.mode == "callback":
            assert self.callback is not None
            self.callback(done, total)
            return
        if self.mode == "bar":
            try:
                if self.bar is not None and self.bar.unit != "frame":  # the step bar gives way
                    self.bar.close()
                    self.bar = None
                if self.bar is None:
                    self.bar = self._make_bar(total, "frame", "writing frames")
                if self.bar is not None:
                    self.bar.update(done - self.bar.n)
                    return
            except (OSError, ValueError) as exc:
                self._failed(exc)
                return
        if self.mode == "lines":
            tenth = 10 * done // max(total, 1)
            if tenth > self._tenth:
                self._tenth = tenth
                self._write(f"{self._elapsed()} frame {done}/{total}")

    # --- the end ----------------------------------------------------------------------------
    def close(self, complete: bool = True, *, summary: bool = False) -> None:
        """End the bar (if one was shown).

        Parameters
        ----------
        complete : bool
            Whether the work ended as planned: a bar of steps then shows all done.
        summary : bool
            Off a terminal, write one last line of the units done, the rate and
            the time taken (as a sweep does).
        """
        if self.bar is not None:
            try:
                if complete and self.bar.total and not self._units:
                    self.bar.update(self.bar.total - self.bar.n)
                self.bar.close()
            except (OSError, ValueError) as exc:
                self._failed(exc)
            self.bar = None
        elif summary and self.mode == "lines":
            now = time.perf_counter()
            head = self.state(now).split(", about")[0]
            self._write(self._prefixed(f"{head}, {format_duration(now - self.t0)}"))
