"""What a compiled function's code depends on, and numba caches keyed by all of it.

numba's on-disk cache (``cache=True``) keys a function's compiled code on its
own file's modification time and size and on its own bytecode: an edit to a
function it calls in another file is not seen, and the stale code would be
loaded again. :func:`source_digest` walks every compiled function, intrinsic
and module a function refers to (its globals and closure cells,
transitively) and hashes the full text of each of their files; the generated
simulation loops are named by it (:mod:`tacitarm.simulation._codegen`), and
:func:`cache_by_sources` makes numba's own cache of a hand-written function
key on it too, so that an edit to any file its code depends on compiles it
afresh.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import os
import types
from pathlib import Path
from typing import Any

from numba import njit
from numba.core.extending import _Intrinsic
from numba.core.registry import CPUDispatcher

__all__ = ["cache_by_sources", "cached_njit", "source_digest"]

#: Packages whose files are not hashed: their versions key the cache instead.
_EXTERNAL = ("numpy", "numba", "math", "llvmlite")


def _code_names(code: types.CodeType) -> set[str]:
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _code_names(const)
    return names


def source_digest(fn: Any) -> tuple[str, list[str]]:
    """SHA-256 of every source a compiled function depends on, and the files read.

    Parameters
    ----------
    fn : numba dispatcher
        A compiled function (``njit``).

    Returns
    -------
    digest : str
        Hex digest over the full text of its file and of the files of every
        compiled function, intrinsic and module it refers to, transitively
        (through its globals and its closure's cells); the code of a function
        defined interactively (no file) is hashed instead.
    files : list of str
        The files read, sorted.
    """
    files: dict[str, bytes] = {}
    extra: list[bytes] = []
    seen: set[int] = set()

    def visit_object(obj: Any) -> None:
        if isinstance(obj, CPUDispatcher):
            visit(obj)
        elif isinstance(obj, types.ModuleType):
            visit_module(obj)
        elif isinstance(obj, _Intrinsic):
            visit_intrinsic(obj)

    def visit_module(mod: types.ModuleType) -> None:
        if mod.__name__.split(".")[0] in _EXTERNAL:
            return
        path = getattr(mod, "__file__", None)
        if path and path.endswith(".py") and path not in files:
            files[path] = Path(path).read_bytes()
            for obj in vars(mod).values():
                if isinstance(obj, CPUDispatcher):
                    visit(obj)

    def visit(disp: Any) -> None:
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
            visit_object(glb.get(name))
        for cell in py.__closure__ or ():
            try:
                visit_object(cell.cell_contents)
            except ValueError:  # an empty cell
                continue

    def visit_intrinsic(obj: Any) -> None:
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


def cache_by_sources(disp: Any) -> Any:
    """Make numba's on-disk cache of ``disp`` key on :func:`source_digest` as well.

    numba stores a "source stamp" (its file's modification time and size) in
    the cache's index and ignores an index whose stamp differs. Before the
    first load or save, the stamp becomes that pair and the digest of every
    source the function depends on, so an edit to a function it calls in
    another file makes the old entry stale. The digest is taken on first use,
    when every function the module defines exists.

    Parameters
    ----------
    disp : numba dispatcher
        A function compiled with ``cache=True``.

    Returns
    -------
    numba dispatcher
        ``disp`` itself.
    """
    if not isinstance(disp, CPUDispatcher):  # NUMBA_DISABLE_JIT: a plain function, no cache
        return disp
    cache = getattr(disp, "_cache", None)
    cache_file = getattr(cache, "_cache_file", None)
    if cache_file is None or not hasattr(cache_file, "_source_stamp"):
        raise RuntimeError(  # numba's cache changed shape: refuse rather than go stale
            f"cannot key the cache of {disp.py_func.__qualname__} on its sources: "
            "numba's cache has no index stamp (an unsupported numba version)"
        )
    stamped = False

    def stamp() -> None:
        nonlocal stamped
        if not stamped:
            cache_file._source_stamp = (cache_file._source_stamp, source_digest(disp)[0])
            stamped = True

    load, save = cache.load_overload, cache.save_overload

    @functools.wraps(load)
    def load_overload(*args: Any, **kwargs: Any) -> Any:
        stamp()
        return load(*args, **kwargs)

    @functools.wraps(save)
    def save_overload(*args: Any, **kwargs: Any) -> Any:
        stamp()
        return save(*args, **kwargs)

    cache.load_overload = load_overload
    cache.save_overload = save_overload
    return disp


def cached_njit(**options: Any) -> Any:
    """``numba.njit(cache=True, **options)`` with the cache keyed on every source.

    See :func:`cache_by_sources`.
    """

    def wrap(fn: Any) -> Any:
        return cache_by_sources(njit(cache=True, **options)(fn))

    return wrap
