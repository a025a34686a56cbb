"""The sweep store: a folder of chunks, then two Parquet tables, that survives any interruption.

Layout of a sweep folder ``DIR``::

    DIR/manifest.json              what the folder holds (written first, atomically)
    DIR/chunks/cycles-00012.arrow  one row per run and cycle of chunk 12
    DIR/chunks/runs-00012.arrow    one row per run of chunk 12
    DIR/runs.parquet               all runs, once the sweep is complete
    DIR/cycles.parquet             all cycles, once the sweep is complete
    DIR/.lock                      held (``flock``) while a sweep writes into DIR

Chunk ``c`` holds the runs ``c * chunk_size`` to ``(c + 1) * chunk_size - 1``
of the experiment, in its order. Every file is written under a temporary
name beside its final one and renamed when complete
(:func:`tacitarm._io.atomic_path`), so a file under its final name is
always whole. A chunk is complete when the manifest records it: its
``cycles-`` file, then its ``runs-`` file are written, then the manifest is
rewritten with the chunk's record under ``"chunk_files"``: the SHA-256 of
each file's bytes, its number of rows and the chunk's run ids (``[first,
stop)``). Each chunk file also carries, in its schema's metadata, the
experiment's digest, its chunk index and its run ids. A kill before the
record leaves a chunk that a resumed sweep computes again (a chunk is a
pure function of the experiment and its index, so the values are the same).

Chunk files are Arrow IPC files (uncompressed): a chunk is written once
and read once, and IPC costs a quarter of Parquet's time to write and read
(measured by ``benchmarks/bench_sweep.py``). When every chunk is complete
the sweep consolidates: it streams the chunks, each checked against its
record, in row groups of at least :data:`ROW_GROUP_ROWS` rows, into
``runs.parquet`` and ``cycles.parquet`` (Parquet, compressed, for keeping),
then marks the manifest ``"complete": true`` with the two tables' SHA-256
and rows under ``"tables"``, then removes ``chunks/``. A kill at any point
of that leaves a folder that :func:`load` reads and that a rerun finishes.
:func:`load` never writes: it reads the consolidated files of a complete
sweep and the complete chunks of a running or interrupted one.

**Verification.** :func:`status`, :func:`load` and a resumed sweep check
every file they use against the manifest's records. A file that is
missing, truncated, garbage, of another experiment, a copy of another
chunk, or otherwise not what was written is named with what is wrong with
it: :func:`status` lists it under ``problems`` (and counts nothing of it as
done), :func:`load` raises :class:`DamagedStoreError`, and a resumed sweep
computes it again (:class:`~tacitarm.sweeps.runner.SweepSummary` says
what it recomputed). A manifest whose values are impossible (a wrong type,
``chunk_size < 1``, ``chunks`` other than ``ceil(runs / chunk_size)``,
``runs`` other than its experiment's) is refused with :class:`StoreError`
naming its key. The store opens its own files without following symbolic
links, and refuses a folder whose ``.lock``, ``manifest.json`` or
``chunks`` is one.

The manifest holds the format, the experiment's name and digest (sha256),
the resolved experiment, the package version, the chunk size, the number
of runs and chunks, and the records above. A sweep refuses to resume into
a folder whose digest, package version or chunk size differ. A manifest of
store format 2 (no records) is read: :func:`load` and :func:`status` check
its tables' run ids and rows; a sweep rerun into it records the digests of
its complete tables, or computes again what it cannot verify.
"""

from __future__ import annotations

import contextlib
import datetime
import errno
import hashlib
import itertools
import json
import logging
import math
import os
import re
import shutil
import stat
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from tacitarm._io import atomic_path, write_text
from tacitarm._validation import ParameterError

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "DamagedStoreError",
    "StoreError",
    "SweepData",
    "format_status",
    "load",
    "status",
]

log = logging.getLogger(__name__)

FORMAT = "tacitarm-sweep"
#: 3: the manifest records each chunk's and table's SHA-256, rows and run ids;
#: 2: chunk files are Arrow IPC, nothing recorded; 1: chunk files are Parquet.
FORMAT_VERSION = 3
#: Store formats this version reads (2 is upgraded by a sweep rerun into it).
READABLE_VERSIONS = (2, 3)
MANIFEST = "manifest.json"
CHUNKS = "chunks"
RUNS = "runs.parquet"
CYCLES = "cycles.parquet"
LOCK = ".lock"
#: Manifest key of the chunk records, and of the consolidated tables' records.
CHUNK_FILES, TABLES = "chunk_files", "tables"
_CHUNK_RE = re.compile(r"^(runs|cycles)-(\d{5,})\.arrow$")
#: Fewest rows per row group of the consolidated Parquet files (chunks are joined up to it).
ROW_GROUP_ROWS = 65536
_TMP_RE = re.compile(r"^\.(manifest|runs|cycles)(-\d{5,})?\.tmp-[^/]*\.(json|parquet|arrow)$")
_HEX64 = re.compile(r"^[0-9a-f]{64}$")
_META_EXPERIMENT, _META_CHUNK, _META_RUNS = (
    b"tacitarm.experiment",
    b"tacitarm.chunk",
    b"tacitarm.run_ids",
)
_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_BLOCK = 1 << 20
#: Largest manifest read [bytes] (one of a million chunks is about 200 MB).
MAX_MANIFEST_BYTES = 1 << 30


class StoreError(ParameterError):
    """A sweep folder that cannot be used as asked (changed experiment, not a sweep, locked).

    Also raised for a manifest whose values are impossible, naming the key,
    and for a folder whose lock, manifest or chunk folder is a symbolic link.
    """


class DamagedStoreError(StoreError):
    """Files of a sweep folder that are missing, damaged or not this sweep's.

    Parameters
    ----------
    root : path-like
        The sweep folder.
    problems : iterable of str
        One line per file: its path and what is wrong with it.

    Attributes
    ----------
    problems : tuple of str
        As given.
    """

    def __init__(self, root: str | os.PathLike[str], problems: Iterable[str]) -> None:
        self.problems = tuple(problems)
        shown = "; ".join(self.problems[:6]) + (" ..." if len(self.problems) > 6 else "")
        n = len(self.problems)
        super().__init__(
            f"the sweep folder {str(root)!r} has {n} damaged file{'s' * (n != 1)}: {shown}; "
            "rerun the sweep (the same command) to compute them again"
        )


class _Damaged(Exception):
    """One file of the store that is not what the manifest says (internal)."""

    def __init__(self, path: Path, what: str) -> None:
        super().__init__(f"{str(path)!r} {what}")
        self.path, self.what = path, what


class SweepData(NamedTuple):
    """The two tables of a sweep, as :func:`load` returns them.

    Attributes
    ----------
    runs : pandas.DataFrame
        One row per run, indexed by ``run`` (sorted).
    cycles : pandas.DataFrame
        One row per run and cycle, sorted by ``run`` and ``cycle``.
    """

    runs: Any
    cycles: Any


# --- names -----------------------------------------------------------------------------------
def chunk_path(root: Path, kind: str, index: int) -> Path:
    """``root/chunks/{kind}-{index:05d}.arrow``."""
    return root / CHUNKS / f"{kind}-{index:05d}.arrow"


def _pq():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:  # pragma: no cover - pyarrow is in the sweeps extra
        raise ImportError("the sweep store needs pyarrow: pip install 'tacitarm[sweeps]'") from exc
    return pa, pq


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


# --- the store's own files, opened without following links -------------------------------------
def _lstat(path: Path) -> os.stat_result | None:
    try:
        return os.lstat(path)
    except FileNotFoundError:
        return None


def _link_text(path: Path) -> str:
    try:
        return f" (to {os.readlink(path)!r})"
    except OSError:
        return ""


def check_own_paths(root: str | os.PathLike[str]) -> None:
    """Refuse ``root`` if its ``.lock``, ``manifest.json`` or ``chunks`` is a link or misplaced.

    The store follows no symbolic link inside its folder: a link there could
    send its files (or the lock file it creates) anywhere, or read files that
    are not the sweep's. ``root`` itself may be a link.

    Parameters
    ----------
    root : str or path-like
        The sweep folder.

    Raises
    ------
    StoreError
        Naming the path and what it is.
    """
    root = Path(root)
    for name, want, what in (
        (LOCK, stat.S_ISREG, "a file"),
        (MANIFEST, stat.S_ISREG, "a file"),
        (CHUNKS, stat.S_ISDIR, "a folder"),
    ):
        path = root / name
        info = _lstat(path)
        if info is None:
            continue
        if stat.S_ISLNK(info.st_mode):
            raise StoreError(
                f"{str(path)!r} is a symbolic link{_link_text(path)}: the sweep store opens "
                "only its own files and follows no links; remove the link (and move what it "
                "points to into its place if that is this sweep's)"
            )
        if not want(info.st_mode):
            raise StoreError(
                f"{str(path)!r} is not {what}: the sweep store keeps its {name} there; "
                "remove it or choose another folder"
            )


def _open_own(path: Path) -> int:
    """A read-only descriptor of the regular file ``path``, never through a link."""
    flags = os.O_RDONLY | _NOFOLLOW | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NONBLOCK", 0)
    if not _NOFOLLOW:  # pragma: no cover - Windows: the check before the open
        info = _lstat(path)
        if info is not None and stat.S_ISLNK(info.st_mode):
            raise _Damaged(path, f"is a symbolic link{_link_text(path)}, not the store's own file")
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise _Damaged(path, "is missing") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP or path.is_symlink():
            raise _Damaged(
                path, f"is a symbolic link{_link_text(path)}, not the store's own file"
            ) from None
        raise _Damaged(path, f"cannot be opened ({exc.strerror or exc})") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise _Damaged(path, "is not a regular file")
    return fd


def _read_own(path: Path) -> bytes:
    """The bytes of the store's file ``path`` (:func:`_open_own`)."""
    with os.fdopen(_open_own(path), "rb") as fh:
        return fh.read()


def _hash_own(path: Path) -> str:
    """SHA-256 (hex) of the store's file ``path``, read in blocks."""
    digest = hashlib.sha256()
    with os.fdopen(_open_own(path), "rb") as fh:
        for block in iter(lambda: fh.read(_BLOCK), b""):
            digest.update(block)
    return digest.hexdigest()


def _hash_path(path: Path) -> str:
    """SHA-256 (hex) of a file this process just wrote (a temporary name)."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(_BLOCK), b""):
            digest.update(block)
    return digest.hexdigest()


# --- manifest --------------------------------------------------------------------------------
def _jsonable(value: Any) -> Any:
    """``value`` as plain JSON (tuples as lists, numpy scalars as numbers, others as text)."""
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else repr(value)
    if isinstance(value, np.generic):
        return _jsonable(value.item())
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    return repr(value)


def read_manifest(root: str | os.PathLike[str]) -> dict[str, Any]:
    """The manifest of sweep folder ``root``, checked.

    Parameters
    ----------
    root : str or path-like
        The sweep folder.

    Returns
    -------
    dict
        The manifest (store format 2 or 3).

    Raises
    ------
    StoreError
        ``root`` is not a sweep folder, its manifest or chunk folder is a
        link, or a manifest value is impossible (the message names the key,
        the value and what is allowed).
    """
    root = Path(root)
    path = root / MANIFEST
    if not root.is_dir():
        raise StoreError(f"{str(root)!r} is not a folder (no sweep there)")
    check_own_paths(root)
    if _lstat(path) is None:
        raise StoreError(f"{str(root)!r} is not a tacitarm sweep folder: it has no {MANIFEST}")
    try:
        fd = _open_own(path)
        with os.fdopen(fd, "rb") as fh:
            data = fh.read(MAX_MANIFEST_BYTES + 1)
        if len(data) > MAX_MANIFEST_BYTES:
            raise StoreError(
                f"{str(path)!r} is larger than {MAX_MANIFEST_BYTES} bytes: not a sweep manifest"
            )
        doc = json.loads(data.decode("utf-8"))
    except _Damaged as exc:
        raise StoreError(f"cannot read the manifest: {exc}") from None
    except (OSError, ValueError) as exc:
        raise StoreError(f"cannot read {str(path)!r}: {exc}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise StoreError(f"{str(path)!r} is not a tacitarm sweep manifest")
    version = doc.get("format_version")
    if isinstance(version, bool) or version not in READABLE_VERSIONS:
        raise StoreError(
            f"{str(path)!r} has store format version {version!r}; this tacitarm reads "
            f"versions {', '.join(map(str, READABLE_VERSIONS))}: choose a new folder, or "
            "remove this one to start over"
        )
    check_manifest(doc, path)
    return doc


def check_manifest(doc: Mapping[str, Any], path: str | os.PathLike[str] = MANIFEST) -> None:
    """Raise :class:`StoreError` unless every value of manifest ``doc`` is possible.

    Parameters
    ----------
    doc : mapping
        A parsed manifest.
    path : str or path-like
        Its file, for the messages.

    Raises
    ------
    StoreError
        Naming the key, the value and what is allowed.
    """

    def bad(key: str, allowed: str, value: Any) -> StoreError:
        return StoreError(
            f"{str(path)!r}: {key} must be {allowed}, got {_show(value)}; the manifest is "
            "damaged or was edited: restore it, or remove the folder to start the sweep over"
        )

    def integer(key: str, value: Any, minimum: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad(key, f"an integer >= {minimum}", value)
        if value < minimum:
            raise bad(key, f"an integer >= {minimum}", value)
        return value

    def text(key: str, value: Any, pattern: re.Pattern[str] | None = None) -> str:
        if not isinstance(value, str) or (pattern is not None and not pattern.match(value)):
            raise bad(key, "64 hexadecimal digits (a SHA-256)" if pattern else "a string", value)
        return value

    text("name", doc.get("name"))
    text("digest", doc.get("digest"), _HEX64)
    text("tacitarm_version", doc.get("tacitarm_version"))
    runs = integer("runs", doc.get("runs"), 0)
    size = integer("chunk_size", doc.get("chunk_size"), 1)
    expected = -(-runs // size)
    chunks = doc.get("chunks")
    if isinstance(chunks, bool) or not isinstance(chunks, int) or chunks != expected:
        raise bad(
            "chunks", f"ceil(runs / chunk_size) = ceil({runs} / {size}) = {expected}", chunks
        )
    complete = doc.get("complete")
    if not isinstance(complete, bool):
        raise bad("complete", "true or false", complete)
    experiment = doc.get("experiment")
    if not isinstance(experiment, dict):
        raise bad("experiment", "a table (the resolved experiment)", experiment)
    n = _document_runs(experiment)
    if n is not None and n != runs:
        raise bad("runs", f"the number of runs of its experiment, {n}", runs)
    swept = doc.get("swept_columns", [])
    if not isinstance(swept, list) or not all(isinstance(c, str) for c in swept):
        raise bad("swept_columns", "a list of strings", swept)
    if doc.get("format_version") == 2:
        return
    records = doc.get(CHUNK_FILES)
    if not isinstance(records, dict):
        raise bad(CHUNK_FILES, "a table of chunk records", records)
    for key, rec in records.items():
        where = f"{CHUNK_FILES}.{key}"
        if not (isinstance(key, str) and key.isdigit() and int(key) < chunks):
            raise bad(f"{CHUNK_FILES} key {key!r}", f"a chunk index from 0 to {chunks - 1}", key)
        index = int(key)
        first, stop = index * size, min((index + 1) * size, runs)
        if not isinstance(rec, dict):
            raise bad(where, "a table (run_ids, runs, cycles)", rec)
        if rec.get("run_ids") != [first, stop]:
            raise bad(f"{where}.run_ids", f"[{first}, {stop}] (the runs of chunk {index})",
                      rec.get("run_ids"))  # fmt: skip
        _check_file_record(rec, "runs", where, bad, integer, text, rows=stop - first)
        _check_file_record(rec, "cycles", where, bad, integer, text)
    tables = doc.get(TABLES)
    if complete or tables is not None:
        if not isinstance(tables, dict):
            raise bad(TABLES, f"a table of the records of {RUNS} and {CYCLES}", tables)
        _check_file_record(tables, RUNS, TABLES, bad, integer, text, rows=runs)
        _check_file_record(tables, CYCLES, TABLES, bad, integer, text)


def _check_file_record(parent, name, where, bad, integer, text, rows: int | None = None) -> None:
    rec = parent.get(name)
    key = f"{where}.{name}"
    if not isinstance(rec, dict):
        raise bad(key, "a table (sha256, rows)", rec)
    text(f"{key}.sha256", rec.get("sha256"), _HEX64)
    n = integer(f"{key}.rows", rec.get("rows"), 0)
    if rows is not None and n != rows:
        raise bad(f"{key}.rows", f"{rows} (one per run)", n)


def _document_runs(document: Mapping[str, Any]) -> int | None:
    """Runs of a loader experiment's document (grid product times samples), else None."""
    sweep = document.get("sweep")
    if not isinstance(sweep, dict) or set(sweep) != {"grid", "sample"}:
        return None
    grid, sample = sweep["grid"], sweep["sample"]
    if not isinstance(grid, dict) or not all(isinstance(v, list) for v in grid.values()):
        return None
    n = 1
    if sample is not None:
        n = sample.get("n") if isinstance(sample, dict) else None
        if isinstance(n, bool) or not isinstance(n, int):
            return None
    return math.prod(len(v) for v in grid.values()) * n


#: The indented JSON of the last few experiment documents written (they do not change
#: during a sweep, and the manifest is rewritten once per chunk): (document, text).
_TEXT_CACHE: list[tuple[Any, str]] = []


def _indented(value: Any, cache: bool = False) -> str:
    """``value`` as JSON indented by 2, its lines after the first indented by 2 more."""
    if cache:
        for obj, text in _TEXT_CACHE:
            if obj is value:
                return text
    text = json.dumps(_jsonable(value), indent=2).replace("\n", "\n  ")
    if cache:
        _TEXT_CACHE.insert(0, (value, text))
        del _TEXT_CACHE[4:]
    return text


def _manifest_text(doc: Mapping[str, Any]) -> str:
    """The manifest as JSON: indented, one line per chunk record (cheap to rewrite).

    The same document as ``json.dumps(doc, indent=2)`` but for the chunk
    records, each on one line.
    """
    items = []
    for key, value in doc.items():
        if key == CHUNK_FILES and isinstance(value, Mapping):
            lines = [f"    {json.dumps(str(k))}: {json.dumps(value[k])}" for k in
                     sorted(value, key=lambda k: int(k) if str(k).isdigit() else -1)]  # fmt: skip
            text = "{\n" + ",\n".join(lines) + "\n  }" if lines else "{}"
        elif value is None or isinstance(value, (bool, int, str)):
            text = json.dumps(value)
        else:
            text = _indented(value, cache=key == "experiment")
        items.append(f"  {json.dumps(str(key))}: {text}")
    return "{\n" + ",\n".join(items) + "\n}\n" if items else "{}\n"


def write_manifest(root: Path, doc: Mapping[str, Any]) -> None:
    """Write ``root/manifest.json`` atomically."""
    write_text(root / MANIFEST, _manifest_text(doc))


def new_manifest(
    *,
    name: str,
    digest: str,
    experiment: Mapping[str, Any],
    version: str,
    chunk_size: int,
    runs: int,
    swept_columns: list[str],
    classifier: str,
) -> dict[str, Any]:
    """The manifest of a new sweep (``"complete": false``, no chunk recorded)."""
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "name": name,
        "digest": digest,
        "experiment": _jsonable(experiment),
        "tacitarm_version": version,
        "chunk_size": chunk_size,
        "runs": runs,
        "chunks": math.ceil(runs / chunk_size) if runs else 0,
        "swept_columns": list(swept_columns),
        "classifier": classifier,
        "created": _now(),
        "complete": False,
        CHUNK_FILES: {},
    }


def _now() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")


def describe_document_changes(old: Any, new: Any, prefix: str = "") -> list[str]:
    """Lines ``key: old -> new`` for every leaf that differs between two JSON documents."""
    old, new = _jsonable(old), _jsonable(new)
    if isinstance(old, dict) and isinstance(new, dict):
        out: list[str] = []
        for key in sorted(set(old) | set(new)):
            path = f"{prefix}.{key}" if prefix else key
            if key not in old:
                out.append(f"{path}: added ({json.dumps(new[key])})")
            elif key not in new:
                out.append(f"{path}: removed (was {json.dumps(old[key])})")
            else:
                out.extend(describe_document_changes(old[key], new[key], path))
        return out
    if old != new:
        return [f"{prefix or '(top level)'}: {json.dumps(old)} -> {json.dumps(new)}"]
    return []


# --- the folder ------------------------------------------------------------------------------
def is_empty_folder(root: Path) -> bool:
    """True when ``root`` holds nothing but temporary files and the lock file."""
    return all(p.name == LOCK or _TMP_RE.match(p.name) for p in root.iterdir())


def remove_temporaries(root: Path) -> int:
    """Remove the temporary files an interrupted write left in ``root`` and its chunks."""
    check_own_paths(root)
    count = 0
    for folder in (root, root / CHUNKS):
        if not folder.is_dir():
            continue
        for p in folder.iterdir():
            info = _lstat(p) if _TMP_RE.match(p.name) else None
            if info is not None and (stat.S_ISREG(info.st_mode) or stat.S_ISLNK(info.st_mode)):
                with contextlib.suppress(OSError):
                    p.unlink()
                    count += 1
    return count


@contextlib.contextmanager
def locked(root: Path) -> Iterator[None]:
    """Hold ``root/.lock`` exclusively (POSIX ``flock``; released by the OS even on SIGKILL).

    The lock file is opened without following a link: a link there is refused.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: no lock
        yield
        return
    check_own_paths(root)
    path = root / LOCK
    flags = os.O_RDWR | os.O_CREAT | _NOFOLLOW | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags | getattr(os, "O_NONBLOCK", 0), 0o666)
    except OSError as exc:
        if exc.errno == errno.ELOOP or path.is_symlink():
            raise StoreError(
                f"{str(path)!r} is a symbolic link{_link_text(path)}: the sweep store opens "
                "only its own files and follows no links; remove the link"
            ) from None
        raise StoreError(f"cannot open the lock file {str(path)!r}: {exc}") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise StoreError(f"{str(path)!r} is not a file: the sweep store keeps its lock there")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise StoreError(
                f"another tacitarm sweep is writing into {str(root)!r} now; "
                "wait for it, or choose another folder"
            ) from None
        yield
    finally:
        os.close(fd)


def chunk_runs(manifest: Mapping[str, Any], index: int) -> range:
    """The run indices of chunk ``index``."""
    size, total = int(manifest["chunk_size"]), int(manifest["runs"])
    return range(index * size, min((index + 1) * size, total))


def _records(manifest: Mapping[str, Any]) -> dict[str, Any]:
    return manifest.get(CHUNK_FILES) or {}


def recorded_chunks(manifest: Mapping[str, Any]) -> set[int]:
    """Indices of the chunks the manifest records as written (not yet checked)."""
    return {int(k) for k in _records(manifest)}


# --- writing ---------------------------------------------------------------------------------
def _ipc_buffer(table: Any):
    pa, _ = _pq()
    sink = pa.BufferOutputStream()
    with pa.ipc.new_file(sink, table.schema) as writer:
        writer.write_table(table)
    return sink.getvalue()


def _check_run_column(table: Any, ids: range, kind: str, index: int) -> None:
    """Raise :class:`RuntimeError` unless the table holds exactly the runs of its chunk."""
    if "run" not in table.column_names:
        raise RuntimeError(f"chunk {index}: its {kind} table has no 'run' column")  # a bug
    run = table.column("run").to_numpy()
    if kind == "runs":
        ok = np.array_equal(run, np.arange(ids.start, ids.stop))
    else:
        ok = run.size == 0 or (
            int(run.min()) >= ids.start
            and int(run.max()) < ids.stop
            and bool(np.all(run[1:] >= run[:-1]))
        )
    if not ok:
        raise RuntimeError(  # a bug of the writer: nothing wrong is stored
            f"chunk {index}: its {kind} table does not hold runs {ids.start} to {ids.stop - 1} "
            "exactly once, in order"
        )


def write_chunk(
    root: Path,
    index: int,
    runs_table: Any,
    cycles_table: Any,
    *,
    digest: str = "",
    run_ids: range | None = None,
) -> dict[str, Any]:
    """Write chunk ``index`` (pyarrow tables): cycles first, then runs, each atomically.

    Parameters
    ----------
    root : pathlib.Path
        The sweep folder (its ``chunks`` folder exists).
    index : int
        The chunk's index.
    runs_table, cycles_table : pyarrow.Table
        The chunk's tables.
    digest : str
        The experiment's digest, kept in each file's schema metadata.
    run_ids : range, optional
        The chunk's runs; the tables are checked to hold exactly them.

    Returns
    -------
    dict
        The chunk's record for the manifest (:func:`record_chunk`):
        ``run_ids`` ``[first, stop]``, and per file (``runs``, ``cycles``)
        its ``sha256`` and ``rows``.
    """
    check_own_paths(root)
    if run_ids is None:
        run = runs_table.column("run").to_pylist()
        run_ids = range(min(run), max(run) + 1) if run else range(0)
    _check_run_column(runs_table, run_ids, "runs", index)
    _check_run_column(cycles_table, run_ids, "cycles", index)
    meta = {
        _META_EXPERIMENT: digest.encode(),
        _META_CHUNK: str(index).encode(),
        _META_RUNS: f"{run_ids.start}:{run_ids.stop}".encode(),
    }
    record: dict[str, Any] = {"run_ids": [run_ids.start, run_ids.stop]}
    for kind, table in (("cycles", cycles_table), ("runs", runs_table)):
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), **meta})
        buf = _ipc_buffer(table)
        with atomic_path(chunk_path(root, kind, index)) as tmp, open(tmp, "wb") as fh:
            fh.write(memoryview(buf))
        record[kind] = {"sha256": hashlib.sha256(memoryview(buf)).hexdigest(),
                        "rows": int(table.num_rows)}  # fmt: skip
    return {"run_ids": record["run_ids"], "runs": record["runs"], "cycles": record["cycles"]}


def record_chunk(root: Path, manifest: dict[str, Any], index: int, record: Mapping) -> None:
    """Add chunk ``index``'s record to ``manifest`` and rewrite it (the chunk is then done)."""
    manifest.setdefault(CHUNK_FILES, {})[str(int(index))] = dict(record)
    write_manifest(root, manifest)


def forget_chunks(root: Path, manifest: dict[str, Any], indices: Iterable[int]) -> None:
    """Remove the records of ``indices`` from ``manifest`` and rewrite it (to compute again)."""
    records = manifest.setdefault(CHUNK_FILES, {})
    gone = [str(i) for i in indices if str(i) in records]
    for key in gone:
        del records[key]
    if gone:
        write_manifest(root, manifest)


def write_ipc(table: Any, path: str | os.PathLike[str]) -> None:
    """Write a pyarrow table as an uncompressed Arrow IPC file."""
    pa, _ = _pq()
    with pa.OSFile(str(path), "wb") as sink, pa.ipc.new_file(sink, table.schema) as writer:
        writer.write_table(table)


def read_ipc(path: str | os.PathLike[str]):
    """Read an Arrow IPC file of the store (whole, into memory, no link followed)."""
    pa, _ = _pq()
    path = Path(path)
    data = _read_own(path)
    try:
        return pa.ipc.open_file(pa.py_buffer(data)).read_all()
    except (pa.ArrowException, OSError, ValueError) as exc:
        raise _Damaged(path, f"is not a whole Arrow IPC file ({exc})") from None


# --- checking ----------------------------------------------------------------------------------
def _describe_ipc(data: bytes, manifest: Mapping[str, Any], index: int, kind: str) -> str:
    """What is wrong with chunk file bytes ``data`` whose digest differs from its record."""
    pa, _ = _pq()
    rec = _records(manifest).get(str(index), {}).get(kind, {})
    try:
        table = pa.ipc.open_file(pa.py_buffer(data)).read_all()
    except (pa.ArrowException, OSError, ValueError) as exc:
        return (
            f"is not a whole Arrow IPC file (truncated or garbage, {len(data)} bytes: "
            f"{str(exc).strip() or type(exc).__name__})"
        )
    meta = table.schema.metadata or {}
    theirs = meta.get(_META_EXPERIMENT, b"").decode(errors="replace")
    ours = str(manifest.get("digest"))
    if theirs and theirs != ours:
        return f"belongs to another experiment (digest {theirs[:12]}; this sweep's is {ours[:12]})"
    ids = chunk_runs(manifest, index)
    want = f"chunk {index} has runs {ids.start} to {ids.stop - 1}"
    chunk = meta.get(_META_CHUNK, b"").decode(errors="replace")
    if chunk and chunk != str(index):
        return f"is a copy of chunk {chunk}, not chunk {index} ({want})"
    if "run" in table.column_names and table.num_rows:
        run = table.column("run").to_numpy()
        lo, hi = int(run.min()), int(run.max())
        if lo < ids.start or hi >= ids.stop:
            return f"holds runs {lo} to {hi}; {want}"
        if kind == "runs" and len(set(run.tolist())) != run.size:
            return f"holds some runs more than once; {want}, once each"
    if rec.get("rows") is not None and table.num_rows != rec["rows"]:
        return f"has {table.num_rows} rows; the manifest records {rec['rows']}"
    return (
        f"differs from what was written (SHA-256 {hashlib.sha256(data).hexdigest()[:12]}; the "
        f"manifest records {str(rec.get('sha256'))[:12]})"
    )


def _describe_parquet(data: bytes, manifest: Mapping[str, Any], name: str) -> str:
    """What is wrong with consolidated table bytes ``data`` whose digest differs."""
    pa, pq = _pq()
    rec = (manifest.get(TABLES) or {}).get(name, {})
    try:
        table = pq.read_table(pa.BufferReader(data))
    except (pa.ArrowException, OSError, ValueError) as exc:
        return (
            f"is not a whole Parquet file (truncated or garbage, {len(data)} bytes: "
            f"{str(exc).strip() or type(exc).__name__})"
        )
    meta = table.schema.metadata or {}
    theirs = meta.get(_META_EXPERIMENT, b"").decode(errors="replace")
    ours = str(manifest.get("digest"))
    if theirs and theirs != ours:
        return f"belongs to another experiment (digest {theirs[:12]}; this sweep's is {ours[:12]})"
    try:
        _check_table_runs(table, manifest, name)
    except ValueError as exc:
        return str(exc)
    if rec.get("rows") is not None and table.num_rows != rec["rows"]:
        return f"has {table.num_rows} rows; the manifest records {rec['rows']}"
    return (
        f"differs from what was written (SHA-256 {hashlib.sha256(data).hexdigest()[:12]}; the "
        f"manifest records {str(rec.get('sha256'))[:12]})"
    )


def _check_table_runs(table: Any, manifest: Mapping[str, Any], name: str) -> None:
    """Raise ValueError unless a consolidated table's run ids fit the sweep."""
    total = int(manifest["runs"])
    if "run" not in table.column_names:
        raise ValueError("has no 'run' column")
    run = table.column("run").to_numpy(zero_copy_only=False)
    if name == RUNS:
        if run.size != total or not np.array_equal(run, np.arange(total)):
            uniq = np.unique(run)
            if uniq.size != run.size:
                raise ValueError(
                    f"holds {run.size} rows of {uniq.size} distinct runs (some twice); the "
                    f"sweep has {total} runs, once each"
                )
            raise ValueError(
                f"holds {run.size} runs ({_span(run)}); the sweep has runs 0 to {total - 1}"
            )
    elif run.size and (
        int(run.min()) < 0 or int(run.max()) >= total or bool(np.any(run[1:] < run[:-1]))
    ):
        raise ValueError(f"holds rows of runs {_span(run)}, not in order within 0 to {total - 1}")


def _span(run: Any) -> str:
    return f"{int(run.min())} to {int(run.max())}" if len(run) else "none"


def _verified_chunk(root: Path, manifest: Mapping[str, Any], index: int, kind: str, parse: bool):
    """Chunk file ``kind`` of chunk ``index`` checked against its record; its table if ``parse``.

    Raises :class:`_Damaged` naming the file and what is wrong with it.
    """
    pa, _ = _pq()
    path = chunk_path(root, kind, index)
    rec = _records(manifest)[str(index)][kind]
    if not parse:
        if _hash_own(path) == rec["sha256"]:
            return None
        raise _Damaged(path, _describe_ipc(_read_own(path), manifest, index, kind))
    data = _read_own(path)
    if hashlib.sha256(data).hexdigest() != rec["sha256"]:
        raise _Damaged(path, _describe_ipc(data, manifest, index, kind))
    try:
        table = pa.ipc.open_file(pa.py_buffer(data)).read_all()
    except (pa.ArrowException, OSError, ValueError) as exc:  # pragma: no cover - as written
        raise _Damaged(path, f"is not a whole Arrow IPC file ({exc})") from None
    return table.replace_schema_metadata(None)


def _verified_table(root: Path, manifest: Mapping[str, Any], name: str, parse: bool, columns=None):
    """Consolidated table ``name`` checked (digest, or run ids in format 2); its table."""
    pa, pq = _pq()
    path = root / name
    rec = (manifest.get(TABLES) or {}).get(name)
    if rec is None:  # store format 2: no digest; the table must hold this sweep's runs
        data = _read_own(path)
        try:
            table = pq.read_table(pa.BufferReader(data))
        except (pa.ArrowException, OSError, ValueError) as exc:
            raise _Damaged(path, f"is not a whole Parquet file ({exc})") from None
        try:
            _check_table_runs(table, manifest, name)
        except ValueError as exc:
            raise _Damaged(path, str(exc)) from None
        if columns is not None:
            table = table.select([c for c in columns if c in table.column_names])
        return table
    if not parse:
        if _hash_own(path) == rec["sha256"]:
            return None
        raise _Damaged(path, _describe_parquet(_read_own(path), manifest, name))
    data = _read_own(path)
    if hashlib.sha256(data).hexdigest() != rec["sha256"]:
        raise _Damaged(path, _describe_parquet(data, manifest, name))
    try:
        table = pq.read_table(pa.BufferReader(data), columns=columns)
    except (pa.ArrowException, OSError, ValueError) as exc:  # pragma: no cover - as written
        raise _Damaged(path, f"is not a whole Parquet file ({exc})") from None
    return table.replace_schema_metadata(None)


def verify_tables(root: Path, manifest: Mapping[str, Any]) -> list[str]:
    """Problems of a complete sweep's ``runs.parquet`` and ``cycles.parquet`` (none: ``[]``)."""
    problems = []
    for name in (RUNS, CYCLES):
        try:
            _verified_table(root, manifest, name, parse=False)
        except _Damaged as exc:
            problems.append(str(exc))
    return problems


def verify_chunks(root: Path, manifest: Mapping[str, Any]) -> tuple[set[int], dict[int, str]]:
    """The recorded chunks whose two files match their records, and the others' problems.

    Returns
    -------
    done : set of int
        Chunks whose files are what was written.
    problems : dict
        Chunk index -> what is wrong (the file named).
    """
    done: set[int] = set()
    problems: dict[int, str] = {}
    for i in sorted(recorded_chunks(manifest)):
        found = []
        for kind in ("runs", "cycles"):
            try:
                _verified_chunk(root, manifest, i, kind, parse=False)
            except _Damaged as exc:
                found.append(str(exc))
        if found:
            problems[i] = "; ".join(found)
        else:
            done.add(i)
    return done, problems


def complete_chunks(root: Path, manifest: Mapping[str, Any]) -> set[int]:
    """Indices of the chunks that are recorded and whose files match their records."""
    if manifest.get("format_version") == 2:
        return set()  # nothing recorded: a rerun computes every chunk again
    return verify_chunks(root, manifest)[0]


def upgrade_manifest(root: Path, manifest: Mapping[str, Any]) -> tuple[dict[str, Any], list[str]]:
    """A store-format-2 manifest as format 3, written; and what must be computed again.

    Complete tables whose run ids fit the sweep get their digests recorded;
    anything else (the chunks of an unfinished sweep, which carry no
    digest, or tables that do not fit) is left to be computed again.

    Returns
    -------
    manifest : dict
        The upgraded manifest (written to ``root``).
    notes : list of str
        What will be computed again, and why.
    """
    doc = dict(manifest)
    doc["format_version"] = FORMAT_VERSION
    doc[CHUNK_FILES] = {}
    notes: list[str] = []
    if manifest.get("complete"):
        tables: dict[str, Any] = {}
        try:
            for name in (RUNS, CYCLES):
                table = _verified_table(root, manifest, name, parse=True)
                tables[name] = {"sha256": _hash_own(root / name), "rows": int(table.num_rows)}
            doc[TABLES] = tables
        except _Damaged as exc:
            notes.append(str(exc))
            doc["complete"] = False
            doc.pop("finished", None)
    else:
        notes.append(
            f"{str(root / CHUNKS)!r}: chunks of store format 2 carry no digests and cannot be "
            "checked"
        )
    check_manifest(doc, root / MANIFEST)
    write_manifest(root, doc)
    return doc, notes


def reopen_damaged(root: Path, manifest: Mapping[str, Any]) -> dict[str, Any]:
    """A complete manifest whose tables are damaged, marked incomplete again (written).

    The records of chunks whose files are gone (removed after the
    consolidation) are dropped; the others are kept, to be checked.
    """
    doc = dict(manifest)
    doc["complete"] = False
    doc.pop(TABLES, None)
    doc.pop("finished", None)
    doc[CHUNK_FILES] = {
        k: rec
        for k, rec in _records(manifest).items()
        if any(_lstat(chunk_path(root, kind, int(k))) for kind in ("runs", "cycles"))
    }
    write_manifest(root, doc)
    return doc


# --- consolidating -----------------------------------------------------------------------------
def _ipc_schema(path: Path):
    pa, _ = _pq()
    with os.fdopen(_open_own(path), "rb") as fh:
        try:
            return pa.ipc.open_file(fh).schema.remove_metadata()
        except (pa.ArrowException, OSError, ValueError) as exc:
            raise _Damaged(path, f"is not a whole Arrow IPC file ({exc})") from None


def _unified_schema(paths: list[Path]):
    pa, _ = _pq()
    schemas = [_ipc_schema(p) for p in paths]
    return pa.unify_schemas(schemas, promote_options="permissive") if schemas else None


def _conform(table, schema):
    """``table`` with the columns of ``schema`` in its order (missing ones as nulls)."""
    pa, _ = _pq()
    if table.schema.equals(schema):
        return table
    cols = []
    for field in schema:
        if field.name in table.column_names:
            col = table.column(field.name)
            cols.append(col if col.type == field.type else col.cast(field.type))
        else:
            cols.append(pa.nulls(table.num_rows, type=field.type))
    return pa.Table.from_arrays(cols, schema=schema)


def consolidate(root: Path, manifest: dict[str, Any]) -> None:
    """Stream the chunks into ``runs.parquet`` and ``cycles.parquet``, mark complete, clean up.

    Chunks are joined into row groups of at least :data:`ROW_GROUP_ROWS`
    rows, so memory stays bounded by about one row group whatever the
    sweep's size. Each chunk file is checked against its record as it is
    read, and the runs table must hold every run once, in order, so no
    wrong table is written. Each step is atomic and the sequence can be
    repeated, so a kill at any point leaves a folder that :func:`load`
    reads and a rerun finishes.

    Raises
    ------
    DamagedStoreError
        A chunk file is not what its record says (nothing is consolidated).
    """
    pa, pq = _pq()
    n = int(manifest["chunks"])
    missing = [i for i in range(n) if str(i) not in _records(manifest)]
    if missing:
        raise RuntimeError(f"chunks {missing[:10]} of {str(root)!r} are not recorded")  # a bug
    records: dict[str, Any] = {}
    digest = str(manifest["digest"])
    try:
        for kind, final in (("cycles", CYCLES), ("runs", RUNS)):
            paths = [chunk_path(root, kind, i) for i in range(n)]
            schema = _unified_schema(paths)
            rows_all = 0
            with atomic_path(root / final) as tmp:
                if schema is None:
                    table = _empty_table(kind)
                    pq.write_table(table.replace_schema_metadata({_META_EXPERIMENT: digest}), tmp)
                else:
                    schema = schema.with_metadata({_META_EXPERIMENT: digest})
                    # dictionary encoding for text only: on float columns it costs three
                    # times the writing time and makes the file larger (bench_sweep.py)
                    text = [f.name for f in schema if pa.types.is_string(f.type)]
                    with pq.ParquetWriter(tmp, schema, use_dictionary=text) as writer:
                        pending: list[Any] = []
                        rows = 0
                        for i in range(n):
                            table = _verified_chunk(root, manifest, i, kind, parse=True)
                            ids = chunk_runs(manifest, i)
                            try:
                                _check_run_column(table, ids, kind, i)
                            except RuntimeError as exc:
                                raise _Damaged(paths[i], str(exc)) from None
                            table = _conform(table, schema)
                            pending.append(table)
                            rows += table.num_rows
                            rows_all += table.num_rows
                            if rows >= ROW_GROUP_ROWS:
                                writer.write_table(pa.concat_tables(pending), row_group_size=rows)
                                pending, rows = [], 0
                        if pending:
                            writer.write_table(
                                pa.concat_tables(pending), row_group_size=max(rows, 1)
                            )
                records[final] = {"sha256": _hash_path(tmp), "rows": rows_all}
    except _Damaged as exc:
        raise DamagedStoreError(root, [str(exc)]) from None
    done = dict(manifest)
    done["complete"] = True
    done["finished"] = _now()
    done[TABLES] = {RUNS: records[RUNS], CYCLES: records[CYCLES]}
    write_manifest(root, done)
    manifest.update(done)
    remove_chunks(root)


def remove_chunks(root: Path) -> None:
    """Remove ``root/chunks`` (after consolidation); a link there is left alone."""
    info = _lstat(root / CHUNKS)
    if info is not None and stat.S_ISDIR(info.st_mode):
        shutil.rmtree(root / CHUNKS, ignore_errors=True)


def _empty_table(kind: str):
    pa, _ = _pq()
    if kind == "runs":
        return pa.table(
            {
                "run": pa.array([], pa.int64()),
                "status": pa.array([], pa.string()),
                "class": pa.array([], pa.string()),
            }
        )
    return pa.table({"run": pa.array([], pa.int64()), "cycle": pa.array([], pa.int64())})


# --- reading ---------------------------------------------------------------------------------
class _Survey(NamedTuple):
    """What a reader found: the tables it read, the chunks done, the problems."""

    runs: Any
    cycles: Any
    chunks_done: set[int]
    complete: bool
    problems: list[str]


def _survey(
    root: Path, manifest: Mapping[str, Any], columns: list[str] | None, cycles: bool
) -> _Survey:
    """Read (and check) the runs, and the cycles if asked, of complete tables or chunks."""
    pa, _ = _pq()
    problems: list[str] = []
    if manifest.get("complete"):
        runs_t = cycles_t = None
        try:
            runs_t = _verified_table(root, manifest, RUNS, parse=True, columns=columns)
        except _Damaged as exc:
            problems.append(str(exc))
        try:
            cycles_t = _verified_table(root, manifest, CYCLES, parse=cycles)
        except _Damaged as exc:
            problems.append(str(exc))
        if not problems:
            n = int(manifest["chunks"])
            return _Survey(runs_t, cycles_t, set(range(n)), True, [])
        # damaged tables: nothing of them counts; chunks left over still may
    if manifest.get("format_version") == 2:
        if not manifest.get("complete"):
            problems.append(
                f"{str(root / MANIFEST)!r} is of store format 2, whose chunks carry no "
                "digests: they cannot be checked, so none is counted (a rerun of the sweep "
                "computes them again)"
            )
        return _Survey(None, None, set(), False, problems)
    done: set[int] = set()
    runs_parts: list[Any] = []
    cycles_parts: list[Any] = []
    for i in sorted(recorded_chunks(manifest)):
        if manifest.get("complete") and not any(
            _lstat(chunk_path(root, kind, i)) for kind in ("runs", "cycles")
        ):
            continue  # removed after the consolidation, as it should be
        tables = []
        for kind, parse in (("runs", True), ("cycles", cycles)):
            try:
                tables.append(_verified_chunk(root, manifest, i, kind, parse=parse))
            except _Damaged as exc:
                problems.append(str(exc))
        if len(tables) < 2:
            continue
        r, c = tables
        done.add(i)
        runs_parts.append(r.select([x for x in columns if x in r.column_names]) if columns else r)
        if cycles:
            cycles_parts.append(c)
    runs_t = pa.concat_tables(runs_parts, promote_options="permissive") if runs_parts else None
    cycles_t = (
        pa.concat_tables(cycles_parts, promote_options="permissive") if cycles_parts else None
    )
    return _Survey(runs_t, cycles_t, done, False, problems)


def _survey_consistent(root: Path, columns: list[str] | None, cycles: bool):
    """:func:`_survey`, again when a sweep changed the manifest meanwhile (consolidated)."""
    for _attempt in range(3):
        manifest = read_manifest(root)
        found = _survey(root, manifest, columns, cycles)
        if not found.problems or read_manifest(root) == manifest:
            return manifest, found
    return manifest, found


def load(out_dir: str | os.PathLike[str]) -> SweepData:
    """The tables of the sweep in ``out_dir``, as pandas DataFrames, checked.

    Works during a sweep (the complete chunks so far), after an interrupted
    one and after a complete one (the consolidated ``runs.parquet`` and
    ``cycles.parquet``); it never writes. Every file read is checked against
    the manifest's record of it (its SHA-256).

    Parameters
    ----------
    out_dir : str or path-like
        The sweep folder (``run_sweep``'s ``out_dir``).

    Returns
    -------
    SweepData
        ``(runs, cycles)``: ``runs`` one row per run, indexed by ``run``, with
        the swept parameters as columns named by their dotted keys, ``status``,
        ``class``, ``reason`` and the last cycle's metrics; ``cycles`` one row
        per run and cycle (columns of :meth:`tacitarm.BatchResult.cycles`).

    Raises
    ------
    StoreError
        ``out_dir`` is not a sweep folder, or its manifest is impossible.
    DamagedStoreError
        A file is missing, damaged or not this sweep's (each named with what
        is wrong); rerunning the sweep computes it again.
    """
    root = Path(out_dir)
    _, found = _survey_consistent(root, None, True)
    if found.problems:
        raise DamagedStoreError(root, found.problems)
    runs = found.runs if found.runs is not None else _empty_table("runs")
    cycles = found.cycles if found.cycles is not None else _empty_table("cycles")
    rdf = runs.to_pandas().sort_values("run", kind="stable").set_index("run")
    cdf = cycles.to_pandas()
    if len(cdf.columns):
        cdf = cdf.sort_values(["run", "cycle"], kind="stable").reset_index(drop=True)
    return SweepData(rdf, cdf)


def status(out_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """How far the sweep in ``out_dir`` got, counting only files that check.

    Parameters
    ----------
    out_dir : str or path-like
        The sweep folder.

    Returns
    -------
    dict
        ``name``, ``digest``, ``tacitarm_version``, ``runs_done``,
        ``runs_total``, ``chunks_done``, ``chunks_total``, ``chunk_size``,
        ``complete`` (consolidated, and its tables check), ``state``
        (``"complete"``, ``"incomplete"`` or ``"damaged"``), ``problems``
        (one line per file that is missing, damaged or not this sweep's,
        naming it; nothing of it is counted as done), ``failures`` (runs whose
        status is not ``"ok"``), ``statuses`` and ``classes`` (counts by
        value) and ``pending_chunks`` (the first 20 chunk indices not done).

    Raises
    ------
    StoreError
        ``out_dir`` is not a sweep folder, or its manifest is impossible.
    """
    root = Path(out_dir)
    manifest, found = _survey_consistent(root, ["run", "status", "class"], False)
    runs = found.runs
    statuses: dict[str, int] = {}
    classes: dict[str, int] = {}
    if runs is not None and runs.num_rows:
        for col, counts in (("status", statuses), ("class", classes)):
            if col in runs.column_names:
                for value in runs.column(col).to_pylist():
                    counts[str(value)] = counts.get(str(value), 0) + 1
    n_chunks = int(manifest["chunks"])
    done = found.chunks_done
    pending = list(itertools.islice((i for i in range(n_chunks) if i not in done), 20))
    state = "damaged" if found.problems else ("complete" if found.complete else "incomplete")
    return {
        "out_dir": str(root),
        "name": manifest.get("name"),
        "digest": manifest.get("digest"),
        "tacitarm_version": manifest.get("tacitarm_version"),
        "runs_done": int(runs.num_rows) if runs is not None else 0,
        "runs_total": int(manifest["runs"]),
        "chunks_done": len(done),
        "chunks_total": n_chunks,
        "chunk_size": int(manifest["chunk_size"]),
        "complete": found.complete,
        "state": state,
        "problems": list(found.problems),
        "failures": sum(n for s, n in statuses.items() if s != "ok"),
        "statuses": dict(sorted(statuses.items())),
        "classes": dict(sorted(classes.items())),
        "pending_chunks": pending,
        "created": manifest.get("created"),
        "finished": manifest.get("finished"),
    }


def format_status(info: Mapping[str, Any]) -> str:
    """:func:`status`'s dict as a few lines of text (for ``tacitarm sweep --status``)."""
    total = info["runs_total"]
    pct = 100.0 * info["runs_done"] / total if total else 100.0
    problems = list(info.get("problems") or [])
    state = "complete" if info["complete"] else "incomplete"
    if problems:
        n = len(problems)
        state = (
            f"damaged: {n} file{'s' * (n != 1)} missing, damaged or not this sweep's (not "
            "counted; rerunning the sweep computes them again)"
        )
    lines = [
        f"sweep {info['name']!r} in {info['out_dir']}: {state}",
        f"  runs    {info['runs_done']} of {total} ({pct:.0f} %)",
        f"  chunks  {info['chunks_done']} of {info['chunks_total']} "
        + (
            f"({info['chunk_size']} runs each)"
            if total >= info["chunk_size"] * info["chunks_total"]
            else f"(up to {info['chunk_size']} runs each)"
        ),
        f"  failures {info['failures']} (runs whose status is not 'ok')",
    ]
    lines.extend(f"  problem {p}" for p in problems[:20])
    if len(problems) > 20:
        lines.append(f"  ... and {len(problems) - 20} more problems")
    if info["statuses"]:
        lines.append("  status  " + ", ".join(f"{k} {v}" for k, v in info["statuses"].items()))
    if info["classes"]:
        lines.append("  classes " + ", ".join(f"{k} {v}" for k, v in info["classes"].items()))
    if info["pending_chunks"] and not info["complete"]:
        more = " ..." if info["chunks_total"] - info["chunks_done"] > 20 else ""
        lines.append("  pending chunks " + " ".join(str(i) for i in info["pending_chunks"]) + more)
    lines.append(f"  tacitarm {info['tacitarm_version']}, digest {str(info['digest'])[:16]}")
    return "\n".join(lines)
