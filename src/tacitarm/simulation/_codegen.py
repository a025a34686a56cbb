"""Generate, compile and cache the simulation loop from its parts.

For one combination of parts (engine step, controller, task, optional force
field), number of joints and lanes, :func:`loop_entry` writes the Python
source of a loop that calls the parts' kernels (the signatures of
:mod:`tacitarm.kernel`), compiles it with numba and returns the compiled
function. The record mode, the sensory delay and the motor noise
are not compiled in: each is a branch that the arrays of a call fix for every
step (see :func:`._template.loop_source`), so one compiled loop serves them
all, and the serial and parallel entries share its compiled ``group``.

Never stale
-----------
The generated file is named by a SHA-256 hash of its own text, of the full
text of every source file its kernels depend on (found by walking the
globals each compiled function refers to, transitively), and of the numba,
numpy and Python versions. numba caches the compiled code beside that file
(``cache=True``); an edit to any kernel's file changes the hash, so a new
file is generated and compiled, and the old cache can never be picked up.

Checked before use
------------------
A cached file is never trusted for what it says. Before a loop is imported,
the bytes of ``loop_<hash>.py`` are compared with the text this process
generates for that hash; what runs is always that text. A file that differs
(truncated, edited, code appended) is rewritten atomically (a temporary
name, then :func:`os.replace`), numba's compiled files for it (``.nbi``,
``.nbc``) are deleted, and one :class:`~tacitarm.TacitarmWarning` names the
cache folder. When numba's compiled files of a function of the loop fail to
load on its first call (garbage, truncated, from a broken write), that
function's ``.nbi`` and ``.nbc`` files are deleted, one warning names their
folder, and numba compiles the function again and saves fresh files: the
failure never reaches the caller as a raw ``UnpicklingError`` or
``EOFError``.

Floating point
--------------
The loop is compiled without fast-math flags, so every operation rounds as
written and a run gives the same bits alone, in either lane of a batch, and
with a zero field, delay or noise as without (tests pin each). The built-in
kernels write their fused multiply-adds out with :func:`tacitarm.kernel.fma`
(one rounding, one instruction). An earlier loop let LLVM fuse them itself
(the ``contract`` flag); once the working arrays moved to the stack (below),
its choices came to differ between the two lanes of a batch, so the fusion
is now explicit. The flags that assume no NaN or infinity were never used:
they would let the compiler delete the divergence check.

Working arrays
--------------
The state, sines and cosines, Jacobian, torques and engine scratch of each
lane live on the stack of the compiled function
(:func:`tacitarm.simulation._loopparts.stack_array`); the state is copied in
before the loop and back after it. The compiler then keeps them in registers
across the inlined kernels instead of storing and reloading them between one
kernel and the next, which made a step about a fifth cheaper (one 70 s run,
and 1000 runs, back to back on this machine).

Lanes
-----
In a batch of :data:`LANES_FROM` runs or more, each loop iteration advances
:data:`LANES` runs by one step, fragment by fragment (see the comment above ``_HEADER``):
independent chains of arithmetic that the processor overlaps. Each lane runs
the code of a run alone and gives its bits (a test diverges one lane of a
pair and compares every run with itself alone). The lanes' code is a plain
compiled function that the parallel loop calls: inlined into numba's
parallel loop, the same code took twice as long to compile.

Where the cache lives
---------------------
In :func:`tacitarm._cache.cache_dir` (``$TACITARM_CACHE_DIR``, else the
package's ``_generated/`` folder, else the user cache folder), which must be
private (see :mod:`tacitarm._cache`). numba's compiled files go to numba's own
cache folder for the loop, which is ``__pycache__`` inside the cache folder
unless ``$NUMBA_CACHE_DIR`` is set; it is checked in the same way.

Compiled once between processes
-------------------------------
A process that finds no compiled code for a loop takes the loop's lock file
(``loop_<hash>.lock``, :class:`tacitarm._cache.CompileLock`) before it
compiles, and holds it until the compile has been saved; another process
that needs the same loop meanwhile waits, then loads it (two test workers, or
a sweep's local processes, starting on an empty cache compiled every loop
twice, each on its own core). A test starts two processes on an empty cache
and finds one compile and one load.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import logging
import sys
import types
import warnings
from pathlib import Path

import numba
import numpy as np

from tacitarm import _io
from tacitarm import _validation as v
from tacitarm._cache import FOLDER_MODE, CompileLock, cache_dir, require_private
from tacitarm._jit import source_digest
from tacitarm.arm.kinematics import endpoint_jacobian_kernel, trig_kernel
from tacitarm.kernel import fma
from tacitarm.simulation import _loopparts, _sessionstate
from tacitarm.simulation._template import _tuple_copy, _tuple_of, loop_source

log = logging.getLogger(__name__)

#: Bump when the template below changes in a way its text does not show.
TEMPLATE_VERSION = "13"

#: Runs one loop iteration advances in lock step, in a batch of :data:`LANES_FROM` runs or more.
LANES = 2

#: The smallest batch whose runs advance in lock-stepped lanes. A smaller batch
#: runs one lane at a time on the loop a single run uses, and so compiles nothing
#: more: the lock-stepped loop takes about two and a half times as long to
#: compile as one lane's (48 s against 20 s of CPU for the paper's parts, on a
#: loaded 2-core machine), and what it gains, about a tenth of the time per
#: step when it was measured, counts only over many runs.
LANES_FROM = 32


def lanes_for(runs: int) -> int:
    """Lanes of the loop that runs a batch of ``runs`` runs: :data:`LANES` or 1."""
    return LANES if runs >= LANES_FROM else 1


def _numba_folder(disp) -> Path | None:
    """The folder of numba's compiled files for a dispatcher (None without a disk cache)."""
    path = getattr(getattr(disp, "_cache", None), "cache_path", None)
    return Path(path) if path else None


def _discard_compiled(folders: set[Path], base: str) -> None:
    """Delete numba's index and data files (``BASE.nbi``, ``BASE.*.nbc``) in ``folders``.

    Parameters
    ----------
    folders : set of pathlib.Path
        numba's cache folders.
    base : str
        The start of the files' names: ``loop_<hash>`` for every compiled
        function of a loop, ``loop_<hash>.run-90.py311`` (numba's
        ``filename_base``) for one.
    """
    for folder in folders:
        for file in [*folder.glob(f"{base}.*nbi"), *folder.glob(f"{base}.*nbc")]:
            with contextlib.suppress(FileNotFoundError):  # another process got there first
                file.unlink()


def _guard_compiled(disps, stem: str, lock: CompileLock | None = None) -> None:
    """Make a failed load of numba's compiled files a recompile, with one warning.

    numba loads a function's compiled code from its cache on the first call
    (``FunctionCache.load_overload``: an index pickle, then a data pickle);
    garbage or a truncated file makes that raise (``UnpicklingError``,
    ``EOFError``, ...). Wrapped here, such a failure deletes that function's
    ``.nbi`` and ``.nbc`` files, warns once for the loop, and reports a cache
    miss: numba compiles the function again and saves fresh files.

    Parameters
    ----------
    disps : iterable of numba dispatchers
        The loop's compiled functions (``cache=True``).
    stem : str
        The generated file's name without ``.py`` (``loop_<hash>``).
    lock : CompileLock, optional
        Taken when a function finds nothing to load, and held until its
        compile ends: another process compiling the same loop is waited for,
        and what it saved is loaded instead of compiled again.
    """
    warned = False

    def guard(cache):
        load = cache.load_overload
        folder = Path(cache.cache_path)
        base = getattr(getattr(cache, "_impl", None), "filename_base", stem)

        def checked_load(sig, target_context):
            nonlocal warned
            try:
                return load(sig, target_context)
            except Exception as exc:
                _discard_compiled({folder}, base)
                if not warned:
                    warned = True
                    warnings.warn(
                        f"compile cache {folder}: the compiled files of {stem}.py could not "
                        f"be loaded ({type(exc).__name__}: {exc}); deleted them, compiling "
                        "the loop again",
                        v.TacitarmWarning,
                        stacklevel=2,
                    )
                return None

        def load_overload(sig, target_context):
            found = checked_load(sig, target_context)
            if found is not None or lock is None:
                return found
            # nothing to load: wait for another process compiling this loop, or compile it
            # here under the lock (released when this function's compile ends)
            lock.acquire()
            return checked_load(sig, target_context)

        return load_overload

    def compile_once(compile_fn):
        def compile(sig):
            depth = lock.depth
            try:
                return compile_fn(sig)
            finally:  # saved (or failed): the other processes may load it (or try)
                lock.release_to(depth)

        return compile

    for disp in disps:
        cache = getattr(disp, "_cache", None)
        if getattr(cache, "load_overload", None) is not None and cache.cache_path:
            cache.load_overload = guard(cache)
            if lock is not None:
                disp.compile = compile_once(disp.compile)


def _verified_source(path: Path, source: str) -> bool:
    """Make ``path`` hold exactly ``source``; True when a differing file was replaced.

    Parameters
    ----------
    path : pathlib.Path
        The generated file, ``loop_<hash>.py``, whose hash covers ``source``.
    source : str
        The text this process generates for that hash.

    Returns
    -------
    bool
        True when a file was there with other bytes (and was rewritten
        atomically), False when it was missing or already right.
    """
    data = source.encode()
    try:
        on_disk = path.read_bytes()
    except FileNotFoundError:
        on_disk = None
    if on_disk == data:
        return False
    _io.write_bytes(path, data)
    return on_disk is not None


def _label(fn) -> str:
    py = fn.py_func
    return f"{py.__module__}.{py.__qualname__}"


@functools.lru_cache(maxsize=256)
def loop_entry(
    engine_fn,
    ctrl_fn,
    task_fn,
    field_fn,
    n: int,
    parallel: bool,
    counts: tuple[int, ...],
    scratch_rows: int,
    lanes: int = 1,
    session: bool = False,
):
    """The compiled loop for these parts (see the module docstring).

    One loop serves every record mode, delay and motor noise (each a branch
    fixed for a call, see :func:`._template.loop_source`); ``parallel``
    picks its entry over numba's threads (``run_parallel``) or on the calling
    thread (``run``), both in one file with one ``group``; ``lanes`` runs
    advance in lock step in each loop iteration (see :data:`LANES`);
    ``session`` builds the loop of a session step
    (:mod:`tacitarm.simulation._template`): it returns the loop and its
    ``make_state``, which builds the one object the loop takes
    (:mod:`._sessionstate`).

    ``counts`` holds the lengths of the engine's params, the controller's
    params and state, the task's params and state, and the field's params and
    state. Memoised per process; cached on disk across processes, and the
    cached files checked before use (see the module docstring).

    Raises
    ------
    tacitarm.ParameterError
        If the cache folder (or numba's folder inside it) is not private to
        this user.
    """

    ne, nc, ncs, nt, nts, nf, nfs = counts
    source = loop_source(
        session=bool(session),
        lanes=int(lanes),
        n=int(n),
        field=field_fn is not None,
        header={
            "version": TEMPLATE_VERSION,
            "engine": _label(engine_fn),
            "controller": _label(ctrl_fn),
            "task": _label(task_fn),
            "field": "none" if field_fn is None else _label(field_fn),
        },
        setup={
            "ep": _tuple_of("E", ne),
            "cp": _tuple_of("C", nc),
            "cs": _tuple_of("CS", ncs),
            "tp": _tuple_of("T", nt),
            "ts": _tuple_of("TS", nts),
            "fp": _tuple_of("F", nf),
            "fs": _tuple_of("FS", nfs),
            "tsc": _tuple_copy("TSC", nts),
            "scratch_rows": int(max(scratch_rows, 1)),
        },
    )
    parts = {
        "engine_fn": engine_fn,
        "ctrl_fn": ctrl_fn,
        "task_fn": task_fn,
        "field_fn": field_fn,
        "trig_kernel": trig_kernel,
        "endpoint_jacobian_kernel": endpoint_jacobian_kernel,
        "state_ok": _loopparts.state_ok,
        "record_row": _loopparts.record_row,
        "next_normal": _loopparts.next_normal,
    }
    h = hashlib.sha256()
    h.update(source.encode())
    for name in sorted(parts):
        fn = parts[name]
        h.update(name.encode())
        if fn is not None:
            h.update(source_digest(fn)[0].encode())
    if session:  # the state object's type, which the loop's code does not show
        h.update(Path(_sessionstate.__file__).read_bytes())
    h.update(f"{numba.__version__} {np.__version__} {sys.version}".encode())
    key = h.hexdigest()[:24]
    folder = cache_dir()
    path = folder / f"loop_{key}.py"
    replaced = _verified_source(path, source)
    # numba's in-tree cache folder, private from the start (where it cannot be
    # made, numba finds another place, checked below)
    with contextlib.suppress(OSError):
        (folder / "__pycache__").mkdir(mode=FOLDER_MODE, exist_ok=True)
    modname = f"tacitarm_generated_loop_{key}"
    module = types.ModuleType(modname)
    module.__file__ = str(path)
    namespace = module.__dict__
    namespace.update({k: f for k, f in parts.items() if f is not None})
    namespace["OK"] = _loopparts.OK
    namespace["stack_array"] = _loopparts.stack_array
    namespace["fma"] = fma
    namespace["SessionState"] = _sessionstate.SessionState
    # what runs is the text generated here, never what the file says
    exec(compile(source, str(path), "exec"), namespace)
    names = ("group", "run", "run_parallel", "make_state")
    disps = tuple(namespace[k] for k in names if k in namespace)
    folders = {f for f in map(_numba_folder, disps) if f is not None}
    for numba_folder in folders:
        if numba_folder.is_dir():
            require_private(numba_folder)
    if replaced:
        _discard_compiled(folders, path.stem)
        warnings.warn(
            f"compile cache {folder}: {path.name} did not match its hash (truncated or "
            "edited); rewrote it and deleted its compiled files",
            v.TacitarmWarning,
            stacklevel=3,
        )
    _guard_compiled(disps, path.stem, CompileLock(folder / f"{path.stem}.lock"))
    sys.modules[modname] = module
    log.debug(
        "loop %s: n=%d, parallel=%s, lanes=%d, session=%s", path.name, n, parallel, lanes, session
    )
    entry = namespace["run_parallel" if parallel else "run"]
    if session:
        return entry, namespace["make_state"]
    return entry
