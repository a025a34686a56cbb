"""The sweep store: a folder of chunks, then two Parquet tables, that survives any interruption.

Layout of a sweep folder ``DIR``::

    DIR/manifest.json              what the folder holds (written first, atomically)
    DIR/chunks/cycles-00012.arrow  one row per run and cycle of chunk 12
    DIR/chunks/runs-00012.arrow    one row per run of chunk 12 (written last)
    DIR/runs.parquet               all runs, once the sweep is complete
    DIR/cycles.parquet             all cycles, once the sweep is complete
    DIR/.lock                      held (``flock``) while a sweep writes into DIR

Chunk ``c`` holds the runs ``c * chunk_size`` to ``(c + 1) * chunk_size - 1``
of the experiment, in its order. Every file is written under a temporary
name beside its final one and renamed when complete
(:func:`tacitarm._io.atomic_path`), so a file under its final name is
always whole. A chunk is complete when its ``runs-`` file exists: its
``cycles-`` file is written first, so a kill between the two leaves an
incomplete chunk, which a resumed sweep computes again (a chunk is a pure
function of the experiment and its index, so the values are the same).

Chunk files are Arrow IPC files (uncompressed): a chunk is written once
and read once, and IPC costs a quarter of Parquet's time to write and read
(measured by ``benchmarks/bench_sweep.py``). When every chunk is complete
the sweep consolidates: it streams the chunks, in row groups of at least
:data:`ROW_GROUP_ROWS` rows, into ``runs.parquet`` and ``cycles.parquet``
(Parquet, compressed, for keeping), then marks the manifest
``"complete": true``, then removes ``chunks/``. A kill at any point of that
leaves a folder that :func:`load` reads and that a rerun finishes.
:func:`load` never writes: it reads the consolidated files of a complete
sweep and the complete chunks of a running or interrupted one.

The manifest holds the format, the experiment's name and digest (sha256),
the resolved experiment, the package version, the chunk size and the
number of runs and chunks. A sweep refuses to resume into a folder whose
digest, package version or chunk size differ.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import logging
import math
import os
import re
import shutil
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, NamedTuple

from tacitarm._io import atomic_path, write_text
from tacitarm._validation import ParameterError

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "StoreError",
    "SweepData",
    "format_status",
    "load",
    "status",
]

log = logging.getLogger(__name__)

FORMAT = "tacitarm-sweep"
FORMAT_VERSION = 2  # 2: chunk files are Arrow IPC (1: Parquet)
MANIFEST = "manifest.json"
CHUNKS = "chunks"
RUNS = "runs.parquet"
CYCLES = "cycles.parquet"
LOCK = ".lock"
_CHUNK_RE = re.compile(r"^(runs|cycles)-(\d{5,})\.arrow$")
#: Fewest rows per row group of the consolidated Parquet files (chunks are joined up to it).
ROW_GROUP_ROWS = 65536
_TMP_RE = re.compile(r"^\.(manifest|runs|cycles)(-\d{5,})?\.tmp-[^/]*\.(json|parquet|arrow)$")


class StoreError(ParameterError):
    """A sweep folder that cannot be used as asked (changed experiment, not a sweep, locked)."""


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
    try:
        import numpy as np

        if isinstance(value, np.generic):
            return _jsonable(value.item())
        if isinstance(value, np.ndarray):
            return _jsonable(value.tolist())
    except ImportError:  # pragma: no cover
        pass
    return repr(value)


def read_manifest(root: str | os.PathLike[str]) -> dict[str, Any]:
    """The manifest of sweep folder ``root``; :class:`StoreError` if it is not a sweep folder."""
    root = Path(root)
    path = root / MANIFEST
    if not root.is_dir():
        raise StoreError(f"{str(root)!r} is not a folder (no sweep there)")
    if not path.is_file():
        raise StoreError(f"{str(root)!r} is not a tacitarm sweep folder: it has no {MANIFEST}")
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise StoreError(f"cannot read {str(path)!r}: {exc}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise StoreError(f"{str(path)!r} is not a tacitarm sweep manifest")
    if doc.get("format_version") != FORMAT_VERSION:
        raise StoreError(
            f"{str(path)!r} has store format version {doc.get('format_version')!r}; "
            f"this tacitarm reads version {FORMAT_VERSION}"
        )
    return doc


def write_manifest(root: Path, doc: Mapping[str, Any]) -> None:
    """Write ``root/manifest.json`` atomically."""
    write_text(root / MANIFEST, json.dumps(_jsonable(doc), indent=2) + "\n")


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
    """The manifest of a new sweep (``"complete": false``)."""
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
    count = 0
    for folder in (root, root / CHUNKS):
        if not folder.is_dir():
            continue
        for p in folder.iterdir():
            if p.is_file() and _TMP_RE.match(p.name):
                with contextlib.suppress(OSError):
                    p.unlink()
                    count += 1
    return count


@contextlib.contextmanager
def locked(root: Path) -> Iterator[None]:
    """Hold ``root/.lock`` exclusively (POSIX ``flock``; released by the OS even on SIGKILL)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: no lock
        yield
        return
    fh = open(root / LOCK, "a+")  # noqa: SIM115 - held for the whole block
    try:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise StoreError(
                f"another tacitarm sweep is writing into {str(root)!r} now; "
                "wait for it, or choose another folder"
            ) from None
        yield
    finally:
        fh.close()


def complete_chunks(root: Path, manifest: Mapping[str, Any]) -> set[int]:
    """Indices of the chunks whose ``runs-`` file exists (and so is whole)."""
    n = int(manifest.get("chunks", 0))
    folder = root / CHUNKS
    done: set[int] = set()
    if not folder.is_dir():
        return done
    for p in folder.iterdir():
        m = _CHUNK_RE.match(p.name)
        if m and m.group(1) == "runs":
            i = int(m.group(2))
            if i < n and chunk_path(root, "cycles", i).is_file():
                done.add(i)
    return done


def chunk_runs(manifest: Mapping[str, Any], index: int) -> range:
    """The run indices of chunk ``index``."""
    size, total = int(manifest["chunk_size"]), int(manifest["runs"])
    return range(index * size, min((index + 1) * size, total))


def write_chunk(root: Path, index: int, runs_table: Any, cycles_table: Any) -> None:
    """Write chunk ``index`` (pyarrow tables): cycles first, then runs, each atomically."""
    for kind, table in (("cycles", cycles_table), ("runs", runs_table)):
        with atomic_path(chunk_path(root, kind, index)) as tmp:
            write_ipc(table, tmp)


def write_ipc(table: Any, path: str | os.PathLike[str]) -> None:
    """Write a pyarrow table as an uncompressed Arrow IPC file."""
    pa, _ = _pq()
    with pa.OSFile(str(path), "wb") as sink, pa.ipc.new_file(sink, table.schema) as writer:
        writer.write_table(table)


def read_ipc(path: str | os.PathLike[str]):
    """Read an Arrow IPC file (whole, into memory) as a pyarrow table."""
    pa, _ = _pq()
    with pa.OSFile(str(path), "rb") as source:
        return pa.ipc.open_file(source).read_all()


def _ipc_schema(path: Path):
    pa, _ = _pq()
    with pa.memory_map(str(path), "r") as source:
        return pa.ipc.open_file(source).schema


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


def _read_tables(paths: list[Path]):
    pa, _ = _pq()
    tables = [read_ipc(p) for p in paths]
    if not tables:
        return None
    return pa.concat_tables(tables, promote_options="permissive")


def consolidate(root: Path, manifest: dict[str, Any]) -> None:
    """Stream the chunks into ``runs.parquet`` and ``cycles.parquet``, mark complete, clean up.

    Chunks are joined into row groups of at least :data:`ROW_GROUP_ROWS`
    rows, so memory stays bounded by about one row group whatever the
    sweep's size. Each step is atomic and the sequence can be repeated, so
    a kill at any point leaves a folder that :func:`load` reads and a rerun
    finishes.
    """
    pa, pq = _pq()
    n = int(manifest["chunks"])
    for kind, final in (("cycles", CYCLES), ("runs", RUNS)):
        paths = [chunk_path(root, kind, i) for i in range(n)]
        schema = _unified_schema(paths)
        with atomic_path(root / final) as tmp:
            if schema is None:
                pq.write_table(_empty_table(kind), tmp)
                continue
            # dictionary encoding for text only: on float columns it costs three
            # times the writing time and makes the file larger (bench_sweep.py)
            text = [f.name for f in schema if pa.types.is_string(f.type)]
            with pq.ParquetWriter(tmp, schema, use_dictionary=text) as writer:
                pending: list[Any] = []
                rows = 0
                for p in paths:
                    table = _conform(read_ipc(p), schema)
                    pending.append(table)
                    rows += table.num_rows
                    if rows >= ROW_GROUP_ROWS:
                        writer.write_table(pa.concat_tables(pending), row_group_size=rows)
                        pending, rows = [], 0
                if pending:
                    writer.write_table(pa.concat_tables(pending), row_group_size=max(rows, 1))
    done = dict(manifest)
    done["complete"] = True
    done["finished"] = _now()
    write_manifest(root, done)
    manifest.update(done)
    remove_chunks(root)


def remove_chunks(root: Path) -> None:
    """Remove ``root/chunks`` (after consolidation)."""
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
def _read(root: Path, manifest: Mapping[str, Any], columns: list[str] | None = None):
    """(runs, cycles) as pyarrow tables, from the consolidated files or the complete chunks."""
    _, pq = _pq()
    if manifest.get("complete") and (root / RUNS).is_file() and (root / CYCLES).is_file():
        runs = pq.read_table(root / RUNS, columns=columns)
        cycles = None if columns is not None else pq.read_table(root / CYCLES)
        return runs, cycles
    done = sorted(complete_chunks(root, manifest))
    runs = _read_tables([chunk_path(root, "runs", i) for i in done])
    if columns is not None and runs is not None:
        runs = runs.select([c for c in columns if c in runs.column_names])
    cycles = None
    if columns is None:
        cycles = _read_tables([chunk_path(root, "cycles", i) for i in done])
    return (
        runs if runs is not None else _empty_table("runs"),
        cycles if cycles is not None or columns is not None else _empty_table("cycles"),
    )


def _read_consistent(root: Path, columns: list[str] | None = None):
    """:func:`_read`, retried once when a sweep consolidated (and removed chunks) meanwhile."""
    for attempt in range(3):
        manifest = read_manifest(root)
        try:
            return manifest, _read(root, manifest, columns)
        except FileNotFoundError:
            if attempt == 2:
                raise
    raise AssertionError("unreachable")  # pragma: no cover


def load(out_dir: str | os.PathLike[str]) -> SweepData:
    """The tables of the sweep in ``out_dir``, as pandas DataFrames.

    Works during a sweep (the complete chunks so far), after an interrupted
    one and after a complete one (the consolidated ``runs.parquet`` and
    ``cycles.parquet``); it never writes.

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
    """
    root = Path(out_dir)
    _, (runs, cycles) = _read_consistent(root)
    rdf = runs.to_pandas().sort_values("run", kind="stable").set_index("run")
    cdf = cycles.to_pandas()
    if len(cdf.columns):
        cdf = cdf.sort_values(["run", "cycle"], kind="stable").reset_index(drop=True)
    return SweepData(rdf, cdf)


def status(out_dir: str | os.PathLike[str]) -> dict[str, Any]:
    """How far the sweep in ``out_dir`` got.

    Parameters
    ----------
    out_dir : str or path-like
        The sweep folder.

    Returns
    -------
    dict
        ``name``, ``digest``, ``tacitarm_version``, ``runs_done``,
        ``runs_total``, ``chunks_done``, ``chunks_total``, ``chunk_size``,
        ``complete`` (consolidated), ``failures`` (runs whose status is not
        ``"ok"``), ``statuses`` and ``classes`` (counts by value) and
        ``pending_chunks`` (the first 20 incomplete chunk indices).
    """
    root = Path(out_dir)
    manifest, (runs, _) = _read_consistent(root, columns=["run", "status", "class"])
    statuses: dict[str, int] = {}
    classes: dict[str, int] = {}
    if runs.num_rows:
        for col, counts in (("status", statuses), ("class", classes)):
            if col in runs.column_names:
                for value in runs.column(col).to_pylist():
                    counts[str(value)] = counts.get(str(value), 0) + 1
    n_chunks = int(manifest["chunks"])
    if manifest.get("complete"):
        done_chunks: set[int] = set(range(n_chunks))
    else:
        done_chunks = complete_chunks(root, manifest)
    pending = [i for i in range(n_chunks) if i not in done_chunks]
    return {
        "out_dir": str(root),
        "name": manifest.get("name"),
        "digest": manifest.get("digest"),
        "tacitarm_version": manifest.get("tacitarm_version"),
        "runs_done": int(runs.num_rows),
        "runs_total": int(manifest["runs"]),
        "chunks_done": len(done_chunks),
        "chunks_total": n_chunks,
        "chunk_size": int(manifest["chunk_size"]),
        "complete": bool(manifest.get("complete")),
        "failures": sum(n for s, n in statuses.items() if s != "ok"),
        "statuses": dict(sorted(statuses.items())),
        "classes": dict(sorted(classes.items())),
        "pending_chunks": pending[:20],
        "created": manifest.get("created"),
        "finished": manifest.get("finished"),
    }


def format_status(info: Mapping[str, Any]) -> str:
    """:func:`status`'s dict as a few lines of text (for ``tacitarm sweep --status``)."""
    total = info["runs_total"]
    pct = 100.0 * info["runs_done"] / total if total else 100.0
    state = "complete" if info["complete"] else "incomplete"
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
    if info["statuses"]:
        lines.append("  status  " + ", ".join(f"{k} {v}" for k, v in info["statuses"].items()))
    if info["classes"]:
        lines.append("  classes " + ", ".join(f"{k} {v}" for k, v in info["classes"].items()))
    if info["pending_chunks"] and not info["complete"]:
        more = " ..." if info["chunks_total"] - info["chunks_done"] > 20 else ""
        lines.append("  pending chunks " + " ".join(str(i) for i in info["pending_chunks"]) + more)
    lines.append(f"  tacitarm {info['tacitarm_version']}, digest {str(info['digest'])[:16]}")
    return "\n".join(lines)
