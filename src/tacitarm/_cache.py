"""Where tacitarm keeps what it compiles, and the checks that the folder is private.

Two kinds of compiled code are cached on disk: the generated simulation loops
with numba's compiled files (:mod:`tacitarm.simulation._codegen`) and the
C libraries of the optimal-control problems (:mod:`tacitarm.optimal._clib`).
Both live under the one folder :func:`cache_dir` returns.

Where the cache lives
---------------------
``$TACITARM_CACHE_DIR`` when set; else ``_generated/`` in the package folder
when it is writable; else the user cache folder (``$XDG_CACHE_HOME/tacitarm``
or ``~/.cache/tacitarm``); else a temporary folder for this process
(``tacitarm-loops-*``), with one warning that compiled code is not kept; it
is removed when the interpreter exits.

Private
-------
A file put in the cache runs as you (numba's files are pickles; the
libraries are loaded as machine code). A folder that other users can write
(writable by its group or by everyone, without the sticky bit of ``/tmp``),
or that belongs to a user other than you, root or the owner of the installed
package (who can change its code anyway), is refused with a
:class:`~tacitarm.ParameterError` that names it and the fix (``chmod go-w``,
or ``TACITARM_CACHE_DIR`` pointed at a folder of your own), as ssh refuses a
key file others can write; it is never used read-only or silently skipped.
The folders tacitarm creates are made ``rwxr-xr-x`` (or narrower, by the
umask).
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import logging
import os
import shutil
import stat
import tempfile
import threading
import time
import warnings
from pathlib import Path

try:  # POSIX; elsewhere processes do not wait for one another's compiles
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

from tacitarm import _validation as v

__all__ = ["FOLDER_MODE", "CompileLock", "cache_dir", "require_private"]

log = logging.getLogger(__name__)

#: Mode of the folders tacitarm creates (narrowed further by the umask).
FOLDER_MODE = 0o755


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(mode=FOLDER_MODE, parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".probe-"):
            pass
        return True
    except OSError:
        return False


def _trusted_owners() -> set[int]:
    """User ids whose folders may hold loops: you, root and the package's owner."""
    package = Path(__file__).resolve().parent
    return {os.geteuid(), 0, package.stat().st_uid}


def _unsafe(folder: Path) -> tuple[str, str] | None:
    """Why other users could put code in ``folder``, and the fix; None when private.

    Parameters
    ----------
    folder : pathlib.Path
        An existing folder.

    Returns
    -------
    tuple of str, or None
        The reason and the command that fixes it.
    """
    if not hasattr(os, "geteuid"):  # no POSIX owners and modes (Windows)
        return None
    info = folder.stat()
    mode = stat.S_IMODE(info.st_mode)
    if mode & (stat.S_IWGRP | stat.S_IWOTH) and not mode & stat.S_ISVTX:
        return (
            f"other users can write to it (mode {mode:#o}, no sticky bit)",
            f"chmod go-w '{folder}'",
        )
    if info.st_uid not in _trusted_owners():
        return (
            f"it belongs to user id {info.st_uid}, not to you (user id {os.geteuid()})",
            f"chown $(id -u) '{folder}'",
        )
    return None


def require_private(folder: Path) -> Path:
    """Return ``folder``, or raise :class:`ParameterError` if other users can put code there.

    Parameters
    ----------
    folder : pathlib.Path
        An existing folder of generated loops or of numba's compiled files.

    Returns
    -------
    pathlib.Path
        ``folder``, unchanged.

    Raises
    ------
    tacitarm.ParameterError
        If the folder is writable by other users (without the sticky bit) or
        belongs to another user; the message names the folder and the fix.
    """
    problem = _unsafe(folder)
    if problem is not None:
        why, fix = problem
        raise v.ParameterError(
            f"compile cache folder {str(folder)!r} is refused: {why}, and compiled code "
            f"put there would run as you; make it yours alone ({fix}) or set "
            "TACITARM_CACHE_DIR to a folder only you can write"
        )
    return folder


def _remove_at_exit(folder: Path) -> None:
    """Remove ``folder`` and its contents when this process's interpreter exits."""
    owner = os.getpid()

    def remove() -> None:
        if os.getpid() == owner:  # not in a forked child that inherited the hook
            shutil.rmtree(folder, ignore_errors=True)

    atexit.register(remove)


@functools.lru_cache(maxsize=1)
def cache_dir() -> Path:
    """The folder of compiled code: generated loops, numba's files, CasADi's libraries.

    Returns
    -------
    pathlib.Path
        An existing folder that this process can write and other users cannot.

    Raises
    ------
    tacitarm.ParameterError
        If ``TACITARM_CACHE_DIR`` is not a writable folder, or the chosen
        folder is writable by other users or belongs to another user.
    """
    env = os.environ.get("TACITARM_CACHE_DIR")
    if env:
        folder = Path(env)
        if not _writable(folder):
            raise v.ParameterError(f"TACITARM_CACHE_DIR = {env!r} is not a writable folder")
        return require_private(folder)
    here = Path(__file__).resolve().parent / "_generated"
    if _writable(here):
        return require_private(here)
    xdg = os.environ.get("XDG_CACHE_HOME")
    user = (Path(xdg) if xdg else Path.home() / ".cache") / "tacitarm"
    if _writable(user):
        log.info("package folder is read-only; caching compiled code in %s", user)
        return require_private(user)
    tmp = Path(tempfile.mkdtemp(prefix="tacitarm-loops-"))
    _remove_at_exit(tmp)
    warnings.warn(
        f"neither the package folder nor {user} is writable: compiled code is kept in "
        f"{tmp} for this process only (set TACITARM_CACHE_DIR to keep them)",
        v.TacitarmWarning,
        stacklevel=3,
    )
    return tmp


class CompileLock:
    """One process at a time compiles what ``path`` names; the others wait, then load it.

    An exclusive ``flock`` on the file ``path`` in the cache folder, taken when a
    process finds no compiled code to load and held until its compile ends: a
    process that finds the lock held waits, then loads what the first one
    saved instead of compiling the same code again (two test workers, or a
    sweep's local processes, starting on an empty cache). The operating
    system drops the lock of a process that dies; a wait longer than
    ``wait_s`` [s] is given up with a logged warning and the process compiles
    too. Re-entrant within a process (a loop's functions compile one inside
    another). Where ``flock`` is missing (Windows) it does nothing.

    Parameters
    ----------
    path : pathlib.Path
        The lock file (created empty, never removed: removing it would let
        two processes hold locks on two files of one name).
    wait_s : float
        The longest wait [s] for another process's compile.
    """

    def __init__(self, path: Path, wait_s: float = 900.0) -> None:
        self.path = Path(path)
        self.wait_s = float(wait_s)
        self.depth = 0
        self._fd: int | None = None
        self._guard = threading.Lock()

    def acquire(self) -> None:
        """Take the lock (or count one more hold); waits while another process holds it."""
        with self._guard:
            self.depth += 1
            if self.depth > 1 or fcntl is None:
                return
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o600)
            except OSError as exc:
                log.warning("compile lock %s: %s; compiling without it", self.path, exc)
                return
            deadline = time.monotonic() + self.wait_s
            told = False
            while True:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    self._fd = fd
                    return
                except BlockingIOError:
                    if not told:
                        log.info("waiting for another process compiling %s", self.path.stem)
                        told = True
                    if time.monotonic() > deadline:
                        os.close(fd)
                        log.warning(
                            "waited %.0f s for another process compiling %s; compiling here too",
                            self.wait_s,
                            self.path.stem,
                        )
                        return
                    time.sleep(0.05)
                except OSError as exc:  # a file system without locks
                    os.close(fd)
                    log.warning("compile lock %s: %s; compiling without it", self.path, exc)
                    return

    def release_to(self, depth: int) -> None:
        """Drop holds down to ``depth``; the lock is released at 0."""
        with self._guard:
            if self.depth <= depth:
                return
            self.depth = max(depth, 0)
            if self.depth == 0 and self._fd is not None:
                fd, self._fd = self._fd, None
                with contextlib.suppress(OSError):
                    fcntl.flock(fd, fcntl.LOCK_UN)
                os.close(fd)
