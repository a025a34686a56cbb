"""Long compiled calls run in a worker thread, so that SIGTERM and Ctrl-C stop them.

Python runs a signal handler only in the main thread and only between
bytecodes: while the main thread is inside one long compiled call (a
simulation loop of minutes), SIGTERM's handler waits until the call
returns. The simulation loop releases the GIL (``nogil=True``), so
:func:`call_interruptibly` runs the call in a daemon thread while the main
thread waits in :meth:`threading.Thread.join`, which a signal interrupts on
POSIX: the handler then raises (``Terminated``, ``KeyboardInterrupt``) at
once and the command ends as it does elsewhere. The worker is left to
finish or to end with the process; it holds no file open for writing (the
command writes its files after the call returns).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any, TypeVar

__all__ = ["call_interruptibly"]

T = TypeVar("T")


def call_interruptibly(fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
    """``fn(*args, **kwargs)``, run so that a signal stops the wait for it.

    In the main thread the call runs in a daemon thread and its result, or
    its exception, is handed back; elsewhere (no signal reaches that thread
    anyway) it is called directly.

    Parameters
    ----------
    fn : callable
        The call, which should release the GIL for most of its time.
    *args, **kwargs
        Its arguments.

    Returns
    -------
    object
        What ``fn`` returned.

    Raises
    ------
    BaseException
        What ``fn`` raised, or what a signal's handler raised while waiting.
    """
    if threading.current_thread() is not threading.main_thread():
        return fn(*args, **kwargs)
    box: dict[str, Any] = {}

    def work() -> None:
        try:
            box["result"] = fn(*args, **kwargs)
        except BaseException as exc:  # handed to the waiting thread
            box["error"] = exc

    worker = threading.Thread(target=work, name="tacitarm-simulation", daemon=True)
    worker.start()
    worker.join()  # a signal's handler runs here, and what it raises ends the wait
    if "error" in box:
        error = box.pop("error")
        try:
            raise error
        finally:
            del error
    return box["result"]
