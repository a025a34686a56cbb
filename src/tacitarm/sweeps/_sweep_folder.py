"""Opening a sweep folder: a new manifest, or this sweep's checked, with what is to be redone.

Part of :mod:`tacitarm.sweeps.runner`: :func:`run_sweep` opens its folder
with :func:`_open` (a new sweep's manifest, or the checks that the folder
holds this experiment, at this version and chunk size) and
:func:`_check_folder` (every stored file against its record; what fails is
computed again).
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from tacitarm.spec import build_run, load_experiment
from tacitarm.sweeps import store as st
from tacitarm.sweeps.chunk import PluginBuilder, classifier_name, default_chunk_size

log = logging.getLogger("tacitarm.sweeps.runner")


def _experiment_document(experiment: Any) -> dict[str, Any]:
    """The resolved experiment as the manifest stores it: name, description, run, sweep."""
    doc: dict[str, Any] = {"name": getattr(experiment, "name", None), "run": experiment.run}
    for attr in ("description", "sweep"):
        value = getattr(experiment, attr, None)
        if value is not None:
            doc[attr] = value
    plugins = tuple(getattr(experiment, "plugins", ()))
    if plugins:
        doc["plugins"] = {"modules": list(plugins)}
    return doc


def _builder(experiment: Any) -> Callable[[Mapping[str, Any]], Any]:
    """``spec -> Run``: the experiment's own ``build_run`` if it has one, else the loader's
    (with its plugins, imported wherever the runs are built)."""
    fn = getattr(experiment, "build_run", None)
    if callable(fn):
        return fn
    plugins = tuple(getattr(experiment, "plugins", ()))
    return PluginBuilder(plugins) if plugins else build_run


def _rebuild(document: Mapping[str, Any]) -> Any:
    """The :class:`~tacitarm.spec.Experiment` a manifest's document describes."""
    sweep = document.get("sweep") or {}
    table: dict[str, Any] = {k: {"values": list(v)} for k, v in sweep.get("grid", {}).items()}
    if sweep.get("sample") is not None:
        table["sample"] = dict(sweep["sample"])
    data: dict[str, Any] = {"name": document.get("name") or "experiment", "run": document["run"]}
    if document.get("plugins"):
        data["plugins"] = dict(document["plugins"])
    if document.get("description"):
        data["description"] = document["description"]
    if table:
        data["sweep"] = table
    return load_experiment(data)


def _changes(experiment: Any, manifest: Mapping[str, Any], document: Mapping[str, Any]):
    """What changed from the folder's experiment to ``experiment``, one line per change."""
    old_doc = manifest.get("experiment", {})
    lines: list[str] = []
    describe = getattr(experiment, "describe_changes", None)
    if callable(describe):
        try:
            lines = [str(x) for x in describe(_rebuild(old_doc))]
        except Exception:  # an older document, or not a loader Experiment: the plain diff
            log.debug("describe_changes failed; using the document diff", exc_info=True)
            lines = []
    if not lines:
        lines = st.describe_document_changes(old_doc, _json_round_trip(document))
    return lines


def _json_round_trip(doc: Mapping[str, Any]) -> Any:
    return json.loads(json.dumps(st._jsonable(doc)))


def _refuse_foreign(root: Path) -> None:
    """Refuse a folder without a manifest that holds anything but the store's own files."""
    if not st.is_empty_folder(root):
        raise st.StoreError(
            f"{str(root)!r} is not empty and is not a tacitarm sweep folder (no "
            f"{st.MANIFEST}); choose a new or empty output folder"
        )


def _open(
    root: Path,
    experiment: Any,
    total: int,
    chunk_size: int | None,
    document: Mapping[str, Any],
    version: str,
    local: bool = False,
) -> tuple[dict[str, Any], bool]:
    """Create the manifest of a new sweep or check that ``root`` holds this one."""
    digest = experiment.digest()
    if os.path.lexists(root / st.MANIFEST):
        manifest = st.read_manifest(root)
        if manifest.get("digest") != digest:
            lines = _changes(experiment, manifest, document)
            what = "; ".join(lines[:12]) + (" ..." if len(lines) > 12 else "")
            raise st.StoreError(
                f"{str(root)!r} holds another experiment ({manifest.get('name')!r}, digest "
                f"{str(manifest.get('digest'))[:12]}), not this one ({experiment.name!r}, "
                f"digest {digest[:12]}); what changed: {what or 'the digest only'}. "
                "Choose a new output folder, or remove this one to start over."
            )
        if manifest.get("tacitarm_version") != version:
            raise st.StoreError(
                f"{str(root)!r} was written by tacitarm {manifest.get('tacitarm_version')}, "
                f"this is tacitarm {version}: the results would mix versions. Choose a new "
                "output folder, or remove this one to start over."
            )
        if chunk_size is not None and chunk_size != manifest["chunk_size"]:
            raise st.StoreError(
                f"{str(root)!r} was started with chunk_size = {manifest['chunk_size']} "
                f"(--chunk-size on the command line), got {chunk_size}; leave it out to "
                "resume"
            )
        if manifest["runs"] != total:
            raise st.StoreError(
                f"{str(root)!r} expects {manifest['runs']} runs, the experiment has {total}"
            )
        return manifest, True
    _refuse_foreign(root)
    size = default_chunk_size(total, local=local) if chunk_size is None else chunk_size
    manifest = st.new_manifest(
        name=str(experiment.name),
        digest=digest,
        experiment=document,
        version=version,
        chunk_size=size,
        runs=total,
        swept_columns=list(experiment.swept_columns()),
        classifier=classifier_name(),
    )
    st.write_manifest(root, manifest)
    return manifest, False


def _check_folder(
    root: Path, manifest: dict[str, Any]
) -> tuple[dict[str, Any], set[int], list[str]]:
    """Check what ``root`` holds against ``manifest``; forget what must be computed again.

    Returns the manifest (rewritten where something is to be computed again),
    the chunks that are done, and one line per file found missing, damaged
    or not this sweep's (each logged as a warning).
    """
    repaired: list[str] = []
    if manifest.get("format_version") != st.FORMAT_VERSION:
        manifest, notes = st.upgrade_manifest(root, manifest)
        for note in notes:
            log.warning("%s: computed again", note)
        repaired.extend(notes)
    n_chunks = int(manifest["chunks"])
    if manifest.get("complete"):
        problems = st.verify_tables(root, manifest)
        if not problems:
            return manifest, set(range(n_chunks)), repaired
        for p in problems:
            log.warning("%s: the sweep computes its chunks again", p)
        repaired.extend(problems)
        manifest = st.reopen_damaged(root, manifest)
    chunks = root / st.CHUNKS
    chunks.mkdir(exist_ok=True)
    st.check_own_paths(root)
    done, bad = st.verify_chunks(root, manifest)
    for p in bad.values():
        log.warning("%s: computed again", p)
    repaired.extend(bad.values())
    st.forget_chunks(root, manifest, bad)
    return manifest, done, repaired
