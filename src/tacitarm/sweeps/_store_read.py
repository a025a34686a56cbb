"""Reading a sweep store: its tables as checked, how far it got, in a few lines.

Part of :mod:`tacitarm.sweeps.store` (which re-exports its public names):
:func:`load` and :func:`status` read the consolidated tables of a complete
sweep and the complete chunks of a running or interrupted one, each checked
against its record; they never write.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple

from tacitarm.sweeps._store_files import (
    CYCLES,
    MANIFEST,
    RUNS,
    DamagedStoreError,
    SweepData,
    _Damaged,
    _empty_table,
    _lstat,
    _pq,
    chunk_path,
)
from tacitarm.sweeps._store_manifest import read_manifest, recorded_chunks
from tacitarm.sweeps._store_verify import _verified_chunk, _verified_table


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
