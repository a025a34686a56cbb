"""Generate, compile and cache the simulation loop from its parts.

For one combination of parts (engine step, controller, task, optional force
field), number of joints, record mode and threading, :func:`loop_entry`
writes the Python source of a loop that calls the parts' kernels (the
signatures of :mod:`tacitarm.kernel`), compiles it with numba and returns
the compiled function.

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
In a batch of two runs or more, each loop iteration advances :data:`LANES`
runs by one step, fragment by fragment (see the comment above ``_HEADER``):
independent chains of arithmetic that the processor overlaps. Each lane runs
the code of a run alone and gives its bits (a test diverges one lane of a
pair and compares every run with itself alone). The lanes' code is a plain
compiled function that the parallel loop calls: inlined into numba's
parallel loop, the same code took twice as long to compile.

Where the cache lives
---------------------
``$TACITARM_CACHE_DIR`` when set; else ``_generated/`` beside this module
when the package folder is writable; else the user cache folder
(``$XDG_CACHE_HOME/tacitarm`` or ``~/.cache/tacitarm``); else a temporary
folder for this process (``tacitarm-loops-*``), with one warning that
compiled loops are not kept; it is removed when the interpreter exits.

numba's compiled files go to numba's own cache folder for the loop, which is
``__pycache__`` inside the cache folder unless ``$NUMBA_CACHE_DIR`` is set.
Both folders must be private: a file put there runs as you (numba's files
are pickles). A folder that other users can write (writable by its group or
by everyone, without the sticky bit of ``/tmp``), or that belongs to a user
other than you, root or the owner of the installed package (who can change
its code anyway), is refused with a :class:`~tacitarm.ParameterError` that
names it and the fix (``chmod go-w``, or ``TACITARM_CACHE_DIR`` pointed at a
folder of your own), as ssh refuses a key file others can write; it is never
used read-only or silently skipped. The folders tacitarm creates are made
``rwxr-xr-x`` (or narrower, by the umask).
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import hashlib
import inspect
import logging
import os
import shutil
import stat
import sys
import tempfile
import types
import warnings
from pathlib import Path

import numba
import numpy as np
from numba.core.extending import _Intrinsic
from numba.core.registry import CPUDispatcher

from tacitarm import _io
from tacitarm import _validation as v
from tacitarm.arm.kinematics import endpoint_jacobian_kernel, trig_kernel
from tacitarm.kernel import fma
from tacitarm.simulation import _loopparts

log = logging.getLogger(__name__)

#: Bump when the template below changes in a way its text does not show.
TEMPLATE_VERSION = "11"

RECORD_MODES = ("full", "every", "cycles")

#: Runs one loop iteration advances in lock step, in a batch of two runs or more.
LANES = 2


#: Mode of the folders tacitarm creates (narrowed further by the umask).
_FOLDER_MODE = 0o755


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(mode=_FOLDER_MODE, parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".probe-"):
            pass
        return True
    except OSError:
        return False


def _trusted_owners() -> set[int]:
    """User ids whose folders may hold loops: you, root and the package's owner."""
    package = Path(__file__).resolve().parents[1]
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


def _require_private(folder: Path) -> Path:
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
            f"compile cache folder {str(folder)!r} is refused: {why}, and a compiled loop "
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
    """The folder of generated loops and their compiled cache (see the module docstring).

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
        return _require_private(folder)
    here = Path(__file__).resolve().parent / "_generated"
    if _writable(here):
        return _require_private(here)
    xdg = os.environ.get("XDG_CACHE_HOME")
    user = (Path(xdg) if xdg else Path.home() / ".cache") / "tacitarm"
    if _writable(user):
        log.info("package folder is read-only; caching compiled loops in %s", user)
        return _require_private(user)
    tmp = Path(tempfile.mkdtemp(prefix="tacitarm-loops-"))
    _remove_at_exit(tmp)
    warnings.warn(
        f"neither the package folder nor {user} is writable: compiled loops are kept in "
        f"{tmp} for this process only (set TACITARM_CACHE_DIR to keep them)",
        v.TacitarmWarning,
        stacklevel=3,
    )
    return tmp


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


def _guard_compiled(disps, stem: str) -> None:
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
    """
    warned = False

    def guard(cache):
        load = cache.load_overload
        folder = Path(cache.cache_path)
        base = getattr(getattr(cache, "_impl", None), "filename_base", stem)

        def load_overload(sig, target_context):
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

        return load_overload

    for disp in disps:
        cache = getattr(disp, "_cache", None)
        if getattr(cache, "load_overload", None) is not None and cache.cache_path:
            cache.load_overload = guard(cache)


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


def _code_names(code: types.CodeType) -> set[str]:
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _code_names(const)
    return names


def _source_digest(fn) -> tuple[str, list[str]]:
    """Digest of every source a compiled function depends on, and the files read."""
    files: dict[str, bytes] = {}
    extra: list[bytes] = []
    seen: set[int] = set()

    def visit_module(mod: types.ModuleType) -> None:
        if mod.__name__.split(".")[0] in ("numpy", "numba", "math", "llvmlite"):
            return
        path = getattr(mod, "__file__", None)
        if path and path.endswith(".py") and path not in files:
            files[path] = Path(path).read_bytes()
            for obj in vars(mod).values():
                if isinstance(obj, CPUDispatcher):
                    visit(obj)

    def visit(disp) -> None:
        if id(disp) in seen:
            return
        seen.add(id(disp))
        py = disp.py_func
        try:
            path = inspect.getsourcefile(py)
        except TypeError:
            path = None
        if path and os.path.exists(path):
            if path not in files:
                files[path] = Path(path).read_bytes()
        else:  # defined interactively: hash its code
            extra.append(py.__code__.co_code + repr(py.__code__.co_consts).encode())
        glb = py.__globals__
        for name in _code_names(py.__code__):
            obj = glb.get(name)
            if isinstance(obj, CPUDispatcher):
                visit(obj)
            elif isinstance(obj, types.ModuleType):
                visit_module(obj)
            elif isinstance(obj, _Intrinsic):
                visit_intrinsic(obj)

    def visit_intrinsic(obj) -> None:
        # an intrinsic's code generator lives in its module's source
        path = inspect.getsourcefile(obj._defn)
        if path and path not in files:
            files[path] = Path(path).read_bytes()

    visit(fn)
    h = hashlib.sha256()
    for path in sorted(files):
        h.update(hashlib.sha256(files[path]).digest())
    for blob in extra:
        h.update(hashlib.sha256(blob).digest())
    return h.hexdigest(), sorted(files)


def _tuple_of(name: str, count: int) -> str:
    items = ", ".join(f"{name}[{i}][b@]" for i in range(count))
    return f"({items},)" if count == 1 else f"({items})"


# The loop is written from fragments in which ``@`` stands for a lane's suffix
# (``_0``, ``_1``, ...): a lane is one run, with its own variables. With several
# lanes, one loop iteration advances every lane by one step, each fragment for
# lane 0, then for lane 1, and so on. The lanes are independent chains of
# arithmetic, so the processor overlaps them; on this machine two lanes made a
# step about 13 % cheaper (back to back, 1000 runs). Each lane runs exactly the
# code of a run alone, so it gives the same bits. A lane whose run stopped (its
# state diverged), or that has no run (the last group may be short), skips its
# fragments behind one well-predicted branch each; the other lanes go on.

_HEADER = """\
# Generated by tacitarm.simulation._codegen (template {version}); do not edit.
# Parts: engine {engine}, controller {controller}, task {task}, field {field}.
# Lanes: {lanes}.
import numpy as np
from numba import njit, prange


@njit(cache=True, nogil=True, error_model="numpy")
def group(gi, n_steps, dt, max_speed, lengths, q0, qd0, E, C, CS, T, TS, F, FS, rec_joint,
          rec_task, stride, acc, n_seg, status, delay_steps, noise_sigma, noise_counter):
    B = q0.shape[0]
    n = {n}
"""

# the parallel loop calls the lanes' code as a function: numba's analysis of a
# parallel loop grows fast with the size of its body (a whole loop inlined
# there took about twice as long to compile)
_ENTRY = """

@njit(cache=True, nogil=True, error_model="numpy", parallel={parallel})
def run(n_steps, dt, max_speed, lengths, q0, qd0, E, C, CS, T, TS, F, FS, rec_joint, rec_task,
        stride, acc, n_seg, status, delay_steps, noise_sigma, noise_counter):
    for gi in {range}((q0.shape[0] + {lanes_minus_1}) // {lanes}):
        # the loop index is unsigned inside numba's parallel loop: one type, one compile
        group(np.int64(gi), n_steps, dt, max_speed, lengths, q0, qd0, E, C, CS, T, TS, F, FS,
              rec_joint, rec_task, stride, acc, n_seg, status, delay_steps, noise_sigma,
              noise_counter)
"""

_SETUP = """\
b@ = gi * {lanes} + {lane}
has@ = b@ < B
alive@ = has@
if not alive@:
    b@ = gi * {lanes}
qin@ = q0[b@]
qdin@ = qd0[b@]
q@ = stack_array({n}, 0)
qd@ = stack_array({n}, 0)
for i in range(n):
    q@[i] = qin@[i]
    qd@[i] = qdin@[i]
L@ = lengths[b@]
st@ = status[b@]
ep@ = {ep}
cp@ = {cp}
cs@ = {cs}
tp@ = {tp}
ts@ = {ts}
fp@ = {fp}
fs@ = {fs}
s@ = stack_array({n}, 0)
c@ = stack_array({n}, 0)
p@ = stack_array(2, 0)
r@ = stack_array(2, 0)
rd@ = stack_array(2, 0)
rdd@ = stack_array(2, 0)
jac@ = stack_array(2, {n})
qc@ = stack_array({n}, 0)
qdc@ = stack_array({n}, 0)
fb@ = stack_array({n}, 0)
ff@ = stack_array({n}, 0)
tau@ = stack_array({n}, 0)
text@ = stack_array({n}, 0)
scratch@ = stack_array({scratch_rows}, {n})
for a in range(2):
    r@[a] = 0.0
    rd@[a] = 0.0
    rdd@[a] = 0.0
for i in range(n):
    fb@[i] = 0.0
    ff@[i] = 0.0
    text@[i] = 0.0
rj@ = rec_joint[b@]
rt@ = rec_task[b@]
ac@ = acc[b@]
if alive@:
    st@[0] = OK
    st@[1] = n_steps
    st@[2] = -1
"""

# the state goes back to the caller's arrays once the loop ends (or stops)
_WRITE_BACK = """\
if has@:
    for i in range(n):
        qin@[i] = q@[i]
        qdin@[i] = qd@[i]
"""

_SENSE_PLAIN_INIT = """\
pc@ = p@
jacc@ = jac@
rc@ = r@
rdc@ = rd@
rddc@ = rdd@
"""

_SENSE_PLAIN = """\
for i in range(n):
    qc@[i] = q@[i]
    qdc@[i] = qd@[i]
"""

_SENSE_DELAY_INIT = """\
D@ = delay_steps[b@]
W@ = D@ + 1
hq@ = np.empty((W@, n))
hqd@ = np.empty((W@, n))
hp@ = np.empty((W@, 2))
hjac@ = np.empty((W@, 2, n))
hr@ = np.empty((W@, 2))
hrd@ = np.empty((W@, 2))
hrdd@ = np.empty((W@, 2))
pc@ = stack_array(2, 0)
jacc@ = stack_array(2, {n})
rc@ = stack_array(2, 0)
rdc@ = stack_array(2, 0)
rddc@ = stack_array(2, 0)
"""

# the controller sees what was sensed D steps ago (the first sample before that)
_SENSE_DELAY = """\
w@ = j % W@
for i in range(n):
    hq@[w@, i] = q@[i]
    hqd@[w@, i] = qd@[i]
    hjac@[w@, 0, i] = jac@[0, i]
    hjac@[w@, 1, i] = jac@[1, i]
for a in range(2):
    hp@[w@, a] = p@[a]
    hr@[w@, a] = r@[a]
    hrd@[w@, a] = rd@[a]
    hrdd@[w@, a] = rdd@[a]
o@ = (j - D@) % W@ if j >= D@ else 0
for i in range(n):
    qc@[i] = hq@[o@, i]
    qdc@[i] = hqd@[o@, i]
    jacc@[0, i] = hjac@[o@, 0, i]
    jacc@[1, i] = hjac@[o@, 1, i]
for a in range(2):
    pc@[a] = hp@[o@, a]
    rc@[a] = hr@[o@, a]
    rdc@[a] = hrd@[o@, a]
    rddc@[a] = hrdd@[o@, a]
"""

# signal-dependent motor noise (Harris and Wolpert 1998): tau_i (1 + sigma eps_i)
_NOISE_INIT = """\
sigma@ = noise_sigma[b@]
counter@ = noise_counter[b@]
"""

_NOISE = """\
for i in range(n):
    tau@[i] = tau@[i] * (1.0 + sigma@ * next_normal(counter@))
"""

_FIELD = """\
field_fn(n, t, q@, qd@, p@, jac@, fp@, fs@, text@)
for i in range(n):
    tau@[i] += text@[i]
"""


def _cycles_code(n: int) -> tuple[str, list[str], str]:
    """Scalar accumulators for ``record="cycles"``: (init, per-step fragments, final flush).

    The sums live in local variables (registers) and are flushed to ``ac[cur]``
    when the segment changes; the slots follow :mod:`._loopparts`.
    """
    names = ["x_cnt", "x_err", "x_a0", "x_b0", "x_sa", "x_sb", "x_saa", "x_sbb", "x_sab"]
    for kind in range(3):
        for i in range(n):
            names += [f"x_{kind}_{i}_abs", f"x_{kind}_{i}_net", f"x_{kind}_{i}_sq"]
    names = [f"{v}@" for v in names]
    zero = "".join(f"{v} = 0.0\n" for v in names) + "cur@ = -1\n"

    def flush(ind: str) -> str:
        return "".join(f"{ind}ac@[cur@, {k}] += {v}\n" for k, v in enumerate(names))

    change = (
        "if seg@ != cur@:\n"
        "    if cur@ >= 0 and cur@ < n_seg:\n"
        + flush(" " * 8)
        + "".join(f"    {v} = 0.0\n" for v in names)
        + "    cur@ = seg@\n"
        "    x_a0@ = q@[0]\n    x_b0@ = q@[1]\n"
    )
    add = (
        "if seg@ >= 0 and seg@ < n_seg:\n"
        "    x_cnt@ += 1.0\n"
        "    ex@ = p@[0] - r@[0]\n    ey@ = p@[1] - r@[1]\n"
        "    x_err@ += fma(ex@, ex@, ey@ * ey@)\n"
        "    xa@ = q@[0] - x_a0@\n    xb@ = q@[1] - x_b0@\n"
        "    x_sa@ += xa@\n    x_sb@ += xb@\n    x_saa@ = fma(xa@, xa@, x_saa@)\n"
        "    x_sbb@ = fma(xb@, xb@, x_sbb@)\n    x_sab@ = fma(xa@, xb@, x_sab@)\n"
    )
    for i in range(n):
        add += f"    w@ = qd@[{i}]\n    f@ = fb@[{i}]\n    g@ = ff@[{i}]\n    tt@ = f@ + g@\n"
        for kind, var in enumerate(("tt@", "f@", "g@")):
            add += (
                f"    pw@ = {var} * w@\n"
                f"    x_{kind}_{i}_abs@ += abs(pw@)\n"
                f"    x_{kind}_{i}_net@ += pw@\n"
                f"    x_{kind}_{i}_sq@ = fma({var}, {var}, x_{kind}_{i}_sq@)\n"
            )
    final = "if cur@ >= 0 and cur@ < n_seg:\n" + flush(" " * 4)
    return zero, [change, add], final


_RECORD = {
    "full": "record_row(n, j, q@, qd@, fb@, ff@, p@, r@, rj@, rt@)\n",
    "every": (
        "if j % stride == 0:\n"
        "    record_row(n, j // stride, q@, qd@, fb@, ff@, p@, r@, rj@, rt@)\n"
    ),
}


def _lane(fragment: str, lane: int, indent: int) -> str:
    """``fragment`` for lane ``lane``, indented by ``indent`` spaces."""
    text = fragment.replace("@", f"_{lane}")
    pad = " " * indent
    return "".join(pad + line if line.strip() else line for line in text.splitlines(True))


def _loop_source(
    *,
    lanes: int,
    n: int,
    record: str,
    delay: bool,
    noise: bool,
    field: bool,
    header: dict[str, object],
    setup: dict[str, object],
) -> str:
    """The text of the generated loop (see the comment above :data:`_HEADER`)."""
    zero, cyc_steps, cyc_final = _cycles_code(n)
    init = _SETUP.format(lanes=lanes, lane="{lane}", n=n, **setup)
    init += _SENSE_DELAY_INIT.replace("{n}", str(n)) if delay else _SENSE_PLAIN_INIT
    init += _NOISE_INIT if noise else ""
    init += zero if record == "cycles" else ""
    units = [
        "seg@ = task_fn(j, t, tp@, ts@, r@, rd@, rdd@)\n",
        "trig_kernel(n, q@, s@, c@)\n",
        "endpoint_jacobian_kernel(n, L@, s@, c@, p@, jac@)\n",
        _SENSE_DELAY if delay else _SENSE_PLAIN,
        "ctrl_fn(n, t, dt, qc@, qdc@, pc@, jacc@, rc@, rdc@, rddc@, cp@, cs@, fb@, ff@)\n",
        "for i in range(n):\n    tau@[i] = fb@[i] + ff@[i]\n",
    ]
    units += [_NOISE] if noise else []
    units += [_FIELD] if field else []
    units += cyc_steps if record == "cycles" else [_RECORD[record]]
    units += ["engine_fn(n, dt, q@, qd@, tau@, s@, c@, ep@, scratch@)\n"]
    out = [_HEADER.format(lanes=lanes, n=n, **header)]
    for k in range(lanes):
        out.append(_lane(init.replace("{lane}", str(k)), k, 4))
    if lanes == 1:
        out.append("    if alive_0:\n        for j in range(n_steps):\n")
        out.append("            t = j * dt\n")
        for unit in units:
            out.append(_lane(unit, 0, 12))
        out.append(_lane("if not state_ok(n, j, q@, qd@, max_speed, st@):\n    break\n", 0, 12))
    else:
        # a lane that stopped (or has no run) skips its fragments; the others go on
        anyone = " or ".join(f"alive_{k}" for k in range(lanes))
        out.append(f"    if {anyone}:\n        for j in range(n_steps):\n")
        out.append("            t = j * dt\n")
        for unit in units:
            for k in range(lanes):
                out.append(_lane("if alive@:\n", k, 12) + _lane(unit, k, 16))
        for k in range(lanes):
            out.append(_lane("if alive@:\n", k, 12))
            out.append(_lane("if not state_ok(n, j, q@, qd@, max_speed, st@):\n", k, 16))
            out.append(_lane("alive@ = False\n", k, 20))
        out.append(f"            if not ({anyone}):\n                break\n")
    for k in range(lanes):
        out.append(_lane(_WRITE_BACK, k, 4))
    if record == "cycles":
        for k in range(lanes):
            out.append(_lane(cyc_final, k, 4))
    out.append(_ENTRY.format(lanes=lanes, lanes_minus_1=lanes - 1, **header))
    return "".join(out)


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
    record: str,
    parallel: bool,
    counts: tuple[int, ...],
    scratch_rows: int,
    delay: bool = False,
    noise: bool = False,
    lanes: int = 1,
):
    """The compiled loop for these parts (see the module docstring).

    ``delay`` builds the loop with a buffer of the sensed signals (the
    controller then sees them ``delay_steps`` steps late); ``noise`` with
    signal-dependent motor noise; ``lanes`` runs advance in lock step in
    each loop iteration (see :data:`LANES`).

    ``counts`` holds the lengths of the engine's params, the controller's
    params and state, the task's params and state, and the field's params and
    state. Memoised per process; cached on disk across processes, and the
    cached files checked before use (see the module docstring).

    Raises
    ------
    tacitarm.ParameterError
        If ``record`` is not one of :data:`RECORD_MODES`, or the cache folder
        (or numba's folder inside it) is not private to this user.
    """

    if record not in RECORD_MODES:
        raise v.ParameterError(f"record must be one of {RECORD_MODES}, got {record!r}")
    ne, nc, ncs, nt, nts, nf, nfs = counts
    source = _loop_source(
        lanes=int(lanes),
        n=int(n),
        record=record,
        delay=bool(delay),
        noise=bool(noise),
        field=field_fn is not None,
        header={
            "version": TEMPLATE_VERSION,
            "engine": _label(engine_fn),
            "controller": _label(ctrl_fn),
            "task": _label(task_fn),
            "field": "none" if field_fn is None else _label(field_fn),
            "parallel": bool(parallel),
            "range": "prange" if parallel else "range",
        },
        setup={
            "ep": _tuple_of("E", ne),
            "cp": _tuple_of("C", nc),
            "cs": _tuple_of("CS", ncs),
            "tp": _tuple_of("T", nt),
            "ts": _tuple_of("TS", nts),
            "fp": _tuple_of("F", nf),
            "fs": _tuple_of("FS", nfs),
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
            h.update(_source_digest(fn)[0].encode())
    h.update(f"{numba.__version__} {np.__version__} {sys.version}".encode())
    key = h.hexdigest()[:24]
    folder = cache_dir()
    path = folder / f"loop_{key}.py"
    replaced = _verified_source(path, source)
    # numba's in-tree cache folder, private from the start (where it cannot be
    # made, numba finds another place, checked below)
    with contextlib.suppress(OSError):
        (folder / "__pycache__").mkdir(mode=_FOLDER_MODE, exist_ok=True)
    modname = f"tacitarm_generated_loop_{key}"
    module = types.ModuleType(modname)
    module.__file__ = str(path)
    namespace = module.__dict__
    namespace.update({k: f for k, f in parts.items() if f is not None})
    namespace["OK"] = _loopparts.OK
    namespace["stack_array"] = _loopparts.stack_array
    namespace["fma"] = fma
    # what runs is the text generated here, never what the file says
    exec(compile(source, str(path), "exec"), namespace)
    disps = (namespace["group"], namespace["run"])
    folders = {f for f in map(_numba_folder, disps) if f is not None}
    for numba_folder in folders:
        if numba_folder.is_dir():
            _require_private(numba_folder)
    if replaced:
        _discard_compiled(folders, path.stem)
        warnings.warn(
            f"compile cache {folder}: {path.name} did not match its hash (truncated or "
            "edited); rewrote it and deleted its compiled files",
            v.TacitarmWarning,
            stacklevel=3,
        )
    _guard_compiled(disps, path.stem)
    sys.modules[modname] = module
    log.debug(
        "loop %s for n=%d, record=%s, parallel=%s, delay=%s, noise=%s, lanes=%d",
        path.name,
        n,
        record,
        parallel,
        delay,
        noise,
        lanes,
    )
    return namespace["run"]
