"""The sweep store's manifest: read and checked, written, created, compared.

Part of :mod:`tacitarm.sweeps.store` (which describes the manifest's keys and
re-exports its public names).
"""

from __future__ import annotations

import datetime
import json
import math
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from tacitarm._io import write_text
from tacitarm.sweeps._store_files import (
    _HEX64,
    CHUNK_FILES,
    CYCLES,
    FORMAT,
    FORMAT_VERSION,
    MANIFEST,
    MAX_MANIFEST_BYTES,
    READABLE_VERSIONS,
    RUNS,
    TABLES,
    StoreError,
    _Damaged,
    _lstat,
    _open_own,
    _show,
    check_own_paths,
)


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


def chunk_runs(manifest: Mapping[str, Any], index: int) -> range:
    """The run indices of chunk ``index``."""
    size, total = int(manifest["chunk_size"]), int(manifest["runs"])
    return range(index * size, min((index + 1) * size, total))


def _records(manifest: Mapping[str, Any]) -> dict[str, Any]:
    return manifest.get(CHUNK_FILES) or {}


def recorded_chunks(manifest: Mapping[str, Any]) -> set[int]:
    """Indices of the chunks the manifest records as written (not yet checked)."""
    return {int(k) for k in _records(manifest)}
