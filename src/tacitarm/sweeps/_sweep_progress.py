"""The progress of a sweep: a tqdm bar, plain periodic lines, a callback, or nothing.

Part of :mod:`tacitarm.sweeps.runner` (its ``progress`` argument).
"""

from __future__ import annotations

import logging
import math
import sys
import time
from collections.abc import Callable
from typing import Any, TextIO

from tacitarm._validation import ParameterError

log = logging.getLogger("tacitarm.sweeps.runner")

#: Seconds between two plain progress lines when stderr is not a terminal.
LINE_INTERVAL_S = 5.0


# --- progress --------------------------------------------------------------------------------
class _Progress:
    """A tqdm bar (terminal), plain periodic lines (not a terminal), a callback, or nothing."""

    def __init__(
        self,
        progress: Any,
        total: int,
        initial: int,
        label: str,
        stream: TextIO | None = None,
        interval: float = LINE_INTERVAL_S,
    ) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.total, self.done, self.label = total, initial, label
        self.initial = initial
        self.callback: Callable[[int, int], Any] | None = None
        self.bar = None
        self.interval = interval
        self.t0 = self.last = time.monotonic()
        if callable(progress):
            self.mode = "callback"
            self.callback = progress
        elif progress in (None, True, "auto"):
            tty = getattr(self.stream, "isatty", None)
            self.mode = "bar" if tty is not None and tty() else "lines"
        elif progress in (False, "off", "none"):
            self.mode = "off"
        elif progress in ("bar", "lines"):
            self.mode = progress
        else:
            raise ParameterError(
                "progress must be None, True, False, 'auto', 'bar', 'lines', 'off' or a "
                f"callable(done, total), got {progress!r}"
            )
        if self.mode == "bar":
            from tqdm.auto import tqdm

            self.bar = tqdm(
                total=total,
                initial=initial,
                unit="run",
                desc=label,
                file=self.stream,
                dynamic_ncols=True,
                smoothing=0.1,
            )
        elif self.mode == "lines" and initial:
            self._line(f"resuming: {initial} of {total} runs already done")

    def _line(self, text: str) -> None:
        try:
            self.stream.write(f"{self.label}: {text}\n")
            self.stream.flush()
        except (OSError, ValueError):  # a closed pipe or stream must not stop the sweep
            log.debug("progress stream closed; no more progress lines", exc_info=True)
            self.mode = "off"

    def update(self, n: int) -> None:
        self.done += n
        if self.bar is not None:
            try:
                self.bar.update(n)
            except (OSError, ValueError):  # as in _line: the sweep goes on without a bar
                self.bar, self.mode = None, "off"
        elif self.callback is not None:
            self.callback(self.done, self.total)
        elif self.mode == "lines":
            now = time.monotonic()
            if now - self.last >= self.interval:
                self.last = now
                self._line(self._state(now))

    def _state(self, now: float) -> str:
        ran = self.done - self.initial
        elapsed = max(now - self.t0, 1e-9)
        rate = ran / elapsed
        pct = 100.0 * self.done / self.total if self.total else 100.0
        left = (self.total - self.done) / rate if rate > 0 else math.inf
        eta = f"about {_duration(left)} left" if math.isfinite(left) else "time left unknown"
        return f"{self.done}/{self.total} runs ({pct:.0f} %), {rate:.3g} runs/s, {eta}"

    def close(self) -> None:
        if self.bar is not None:
            try:
                self.bar.close()
            except (OSError, ValueError):
                self.bar = None
        elif self.mode == "lines":
            now = time.monotonic()
            self._line(self._state(now).split(", about")[0] + f", {_duration(now - self.t0)}")


def _duration(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"
