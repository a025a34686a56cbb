"""Faults injected into a sweep store: each is named, never counted, and a resume recomputes it.

Every fault is tried on a complete folder (consolidated tables) and on an
unfinished one (chunks 0 and 1 of 3 stored), where it applies. After each,
``status`` names the file and what is wrong (and counts nothing of it),
``load`` raises :class:`DamagedStoreError` naming it (never a raw pyarrow
error), and a rerun of the sweep computes it again and ends with tables
bit for bit those of an uninterrupted sweep. An impossible manifest and a
symbolic link among the store's own names are refused, naming the key or
the path, before anything is read or written.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import textwrap
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from tacitarm.cli import main
from tacitarm.sweeps import load, run_sweep, runner, status
from tacitarm.sweeps import store as st
from tacitarm.sweeps.store import DamagedStoreError, StoreError
from test_store import assert_same_store, small_experiment

CHUNK = 2  # 6 runs of 2 s in 3 chunks
MOMENTS = ("complete", "unfinished")


def experiment(k: float = 20.0):
    """6 short tacit runs (one k, 3 C, 2 loads); another ``k`` is another experiment."""
    return small_experiment(duration_s=2.0, ks=(k,))


def _sweep(out: Path, exp, *, stop_at: int | None = None) -> Path:
    """A sweep of ``exp`` into ``out``; with ``stop_at``, interrupted before that chunk."""
    if stop_at is None:
        run_sweep(exp, out, chunk_size=CHUNK, progress=False)
        return out
    real = runner.compute_chunk

    def stop(index, *args, **kwargs):
        if index == stop_at:
            raise KeyboardInterrupt
        return real(index, *args, **kwargs)

    with pytest.MonkeyPatch.context() as m:
        m.setattr(runner, "compute_chunk", stop)
        with pytest.raises(KeyboardInterrupt):
            run_sweep(exp, out, chunk_size=CHUNK, progress=False)
    return out


@pytest.fixture(scope="module")
def templates(tmp_path_factory) -> dict[str, Path]:
    """The reference (uninterrupted) sweep, and folders to copy: complete, unfinished, foreign."""
    base = tmp_path_factory.mktemp("faults")
    return {
        "reference": _sweep(base / "reference", experiment()),
        "complete": _sweep(base / "complete", experiment()),
        "unfinished": _sweep(base / "unfinished", experiment(), stop_at=2),
        "foreign-complete": _sweep(base / "foreign-complete", experiment(30.0)),
        "foreign-unfinished": _sweep(base / "foreign-unfinished", experiment(30.0), stop_at=2),
    }


def _copy(templates, moment: str, tmp_path: Path) -> Path:
    out = tmp_path / "s"
    shutil.copytree(templates[moment], out, symlinks=True)
    return out


def _named(out: Path, name: str, what: str) -> None:
    """status names ``out/name`` with ``what``; load raises naming it too."""
    info = status(out)
    path = str(out / name)
    assert info["state"] == "damaged" and not info["complete"], info
    assert any(path in p and what in p for p in info["problems"]), info["problems"]
    text = st.format_status(info)
    assert "damaged" in text and path in text
    with pytest.raises(DamagedStoreError, match=re.escape(what)) as err:
        load(out)
    assert path in str(err.value) and "rerun the sweep" in str(err.value)


def _resumes(out: Path, templates, name: str | None = None) -> None:
    """A rerun computes again what was damaged and ends identical to the reference."""
    summary = run_sweep(experiment(), out, progress=False)
    assert summary.complete and summary.runs_done == 6
    if name is not None:
        assert any(str(out / name) in r for r in summary.repaired), summary.repaired
        assert "computed again" in str(summary)
    info = status(out)
    assert info["state"] == "complete" and info["problems"] == [] and info["runs_done"] == 6
    assert_same_store(templates["reference"], out)
    runs, _ = load(out)
    assert runs.index.is_unique and list(runs.index) == list(range(6))
    assert not (out / "chunks").exists()


# --- tables and chunks: missing, foreign, garbage, truncated, copied, linked ------------------
@pytest.mark.parametrize("moment", MOMENTS)
def test_missing_file(templates, tmp_path, moment):
    out = _copy(templates, moment, tmp_path)
    name = "runs.parquet" if moment == "complete" else "chunks/runs-00001.arrow"
    (out / name).unlink()
    _named(out, name, "is missing")
    info = status(out)
    assert info["runs_done"] == (0 if moment == "complete" else 2)
    _resumes(out, templates, name)


@pytest.mark.parametrize("moment", MOMENTS)
def test_file_of_another_experiment(templates, tmp_path, moment):
    out = _copy(templates, moment, tmp_path)
    name = "runs.parquet" if moment == "complete" else "chunks/runs-00001.arrow"
    shutil.copyfile(templates[f"foreign-{moment}"] / name, out / name)
    _named(out, name, "belongs to another experiment")
    _resumes(out, templates, name)


def test_foreign_table_of_fewer_runs(templates, tmp_path):
    """A runs.parquet of 2 runs, written by someone else (no metadata of ours)."""
    out = _copy(templates, "complete", tmp_path)
    table = pq.read_table(out / "runs.parquet").slice(0, 2).replace_schema_metadata(None)
    pq.write_table(table, out / "runs.parquet")
    _named(out, "runs.parquet", "holds 2 runs (0 to 1); the sweep has runs 0 to 5")
    assert status(out)["runs_done"] == 0
    _resumes(out, templates, "runs.parquet")


def test_table_with_runs_twice(templates, tmp_path):
    out = _copy(templates, "complete", tmp_path)
    table = pq.read_table(out / "runs.parquet").replace_schema_metadata(None)
    pq.write_table(pa.concat_tables([table.slice(0, 4), table.slice(0, 2)]), out / "runs.parquet")
    _named(out, "runs.parquet", "some twice")
    _resumes(out, templates, "runs.parquet")


@pytest.mark.parametrize("moment", MOMENTS)
def test_garbage_file(templates, tmp_path, moment):
    out = _copy(templates, moment, tmp_path)
    if moment == "complete":
        name, what = "cycles.parquet", "is not a whole Parquet file"
    else:
        name, what = "chunks/cycles-00000.arrow", "is not a whole Arrow IPC file"
    (out / name).write_bytes(b"garbage, not a table\n" * 10)
    _named(out, name, what)
    _resumes(out, templates, name)


@pytest.mark.parametrize("moment", MOMENTS)
def test_truncated_file(templates, tmp_path, moment):
    out = _copy(templates, moment, tmp_path)
    if moment == "complete":
        name, what = "cycles.parquet", "is not a whole Parquet file (truncated"
    else:
        name, what = "chunks/runs-00001.arrow", "is not a whole Arrow IPC file (truncated"
    data = (out / name).read_bytes()
    (out / name).write_bytes(data[: len(data) // 2])
    _named(out, name, what)
    info = status(out)
    if moment == "unfinished":
        assert info["chunks_done"] == 1 and info["runs_done"] == 2
        assert info["pending_chunks"] == [1, 2]
    _resumes(out, templates, name)


def test_chunk_copied_over_another(templates, tmp_path):
    out = _copy(templates, "unfinished", tmp_path)
    for kind in ("runs", "cycles"):
        shutil.copyfile(out / f"chunks/{kind}-00000.arrow", out / f"chunks/{kind}-00001.arrow")
    _named(out, "chunks/runs-00001.arrow", "is a copy of chunk 0, not chunk 1")
    assert status(out)["runs_done"] == 2
    _resumes(out, templates, "chunks/runs-00001.arrow")


def test_rows_changed_inside_a_chunk(templates, tmp_path):
    """A chunk rewritten with one row dropped (its metadata kept) is inconsistent."""
    out = _copy(templates, "unfinished", tmp_path)
    path = out / "chunks/cycles-00001.arrow"
    table = st.read_ipc(path)
    st.write_ipc(table.slice(0, table.num_rows - 1), path)
    _named(out, "chunks/cycles-00001.arrow", "rows; the manifest records")
    _resumes(out, templates, "chunks/cycles-00001.arrow")


@pytest.mark.parametrize("moment", MOMENTS)
def test_linked_file_is_not_followed(templates, tmp_path, moment):
    out = _copy(templates, moment, tmp_path)
    name = "runs.parquet" if moment == "complete" else "chunks/runs-00000.arrow"
    elsewhere = tmp_path / "elsewhere.bin"
    shutil.copyfile(out / name, elsewhere)  # the same bytes, behind a link
    (out / name).unlink()
    os.symlink(elsewhere, out / name)
    before = elsewhere.read_bytes()
    _named(out, name, "is a symbolic link")
    _resumes(out, templates, name)
    assert not (out / name).is_symlink()
    assert elsewhere.read_bytes() == before  # the link's target was never written


def test_table_damaged_with_chunks_left(templates, tmp_path, monkeypatch):
    """Killed before the clean-up, then a table damaged: the checked chunks are kept."""
    out = tmp_path / "s"

    def killed(root):
        raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr(st, "remove_chunks", killed)
        with pytest.raises(KeyboardInterrupt):
            run_sweep(experiment(), out, chunk_size=CHUNK, progress=False)
    (out / "cycles.parquet").write_bytes(b"PAR1 not really")
    _named(out, "cycles.parquet", "is not a whole Parquet file")
    assert status(out)["chunks_done"] == 3  # the chunks still check
    seen: list[int] = []
    real = runner.compute_chunk
    monkeypatch.setattr(
        runner, "compute_chunk", lambda i, *a, **k: seen.append(i) or real(i, *a, **k)
    )
    _resumes(out, templates, "cycles.parquet")
    assert seen == []  # consolidated again from the chunks that check


def test_damage_after_the_check_is_never_a_success(templates, tmp_path, monkeypatch):
    """A chunk damaged between the resume's check and the consolidation: a clear error."""
    out = _copy(templates, "unfinished", tmp_path)
    real = st.verify_chunks

    def then_truncate(root, manifest):
        found = real(root, manifest)
        path = root / "chunks/cycles-00000.arrow"
        path.write_bytes(path.read_bytes()[:100])
        return found

    monkeypatch.setattr(st, "verify_chunks", then_truncate)
    with pytest.raises(DamagedStoreError, match=r"cycles-00000\.arrow' is not a whole Arrow"):
        run_sweep(experiment(), out, progress=False)
    assert not (out / "runs.parquet").exists() and not (out / "cycles.parquet").exists()
    monkeypatch.undo()
    _resumes(out, templates, "chunks/cycles-00000.arrow")


# --- impossible manifests -----------------------------------------------------------------------
@pytest.mark.parametrize("moment", MOMENTS)
@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("chunk_size", 0, "chunk_size must be an integer >= 1, got 0"),
        ("chunk_size", "2", "chunk_size must be an integer >= 1, got '2'"),
        ("chunks", 10**12, "chunks must be ceil(runs / chunk_size) = ceil(6 / 2) = 3, got 1000"),
        ("runs", 10**12, "runs must be the number of runs of its experiment, 6, got 1000"),
        ("complete", "yes", "complete must be true or false, got 'yes'"),
        ("digest", 12, "digest must be 64 hexadecimal digits"),
        ("chunk_files", [], "chunk_files must be a table of chunk records, got []"),
    ],
)
def test_impossible_manifest_is_refused(templates, tmp_path, moment, key, value, message):
    out = _copy(templates, moment, tmp_path)
    path = out / "manifest.json"
    good = path.read_text()
    doc = json.loads(good)
    if key == "runs":
        doc["chunks"] = -(-value // doc["chunk_size"])  # consistent, so the runs are named
    doc[key] = value
    path.write_text(json.dumps(doc))
    files = sorted(p.name for p in out.rglob("*"))
    for call in (status, load, lambda o: run_sweep(experiment(), o, progress=False)):
        with pytest.raises(StoreError) as err:
            call(out)
        assert str(path) in str(err.value) and message in str(err.value), str(err.value)
    assert sorted(p.name for p in out.rglob("*")) == files  # nothing consolidated or removed
    path.write_text(good)
    _resumes(out, templates)


def test_record_of_a_chunk_with_wrong_runs_is_refused(templates, tmp_path):
    out = _copy(templates, "unfinished", tmp_path)
    doc = json.loads((out / "manifest.json").read_text())
    doc["chunk_files"]["1"]["run_ids"] = [0, 2]
    (out / "manifest.json").write_text(json.dumps(doc))
    with pytest.raises(StoreError, match=r"chunk_files\.1\.run_ids must be \[2, 4\]"):
        status(out)
    doc["chunk_files"]["7"] = doc["chunk_files"].pop("1")
    (out / "manifest.json").write_text(json.dumps(doc))
    with pytest.raises(StoreError, match=r"chunk_files key '7' must be a chunk index from 0 to 2"):
        run_sweep(experiment(), out, progress=False)


# --- symbolic links among the store's own names --------------------------------------------------
def _refused(out: Path, name: str) -> None:
    for call in (status, load, lambda o: run_sweep(experiment(), o, progress=False)):
        with pytest.raises(StoreError, match="is a symbolic link") as err:
            call(out)
        assert repr(str(out / name)) in str(err.value)


@pytest.mark.parametrize("moment", MOMENTS)
def test_dangling_lock_link_is_refused(templates, tmp_path, moment):
    out = _copy(templates, moment, tmp_path)
    target = tmp_path / "outside" / "lock-target"
    target.parent.mkdir()
    (out / ".lock").unlink()
    os.symlink(target, out / ".lock")
    _refused(out, ".lock")
    assert not target.exists()  # the link's target was not created
    (out / ".lock").unlink()
    _resumes(out, templates)


def test_dangling_lock_link_in_a_new_folder_is_refused(tmp_path):
    out = tmp_path / "s"
    out.mkdir()
    os.symlink(tmp_path / "target", out / ".lock")
    with pytest.raises(StoreError, match=r"\.lock' is a symbolic link"):
        run_sweep(experiment(), out, chunk_size=CHUNK, progress=False)
    assert not (tmp_path / "target").exists() and not (out / "manifest.json").exists()


@pytest.mark.parametrize("moment", MOMENTS)
def test_linked_chunk_folder_is_refused(templates, tmp_path, moment):
    out = _copy(templates, moment, tmp_path)
    elsewhere = tmp_path / "elsewhere"
    if moment == "unfinished":
        shutil.move(out / "chunks", elsewhere)
    else:
        elsewhere.mkdir()
    os.symlink(elsewhere, out / "chunks")
    before = sorted(p.name for p in elsewhere.iterdir())
    _refused(out, "chunks")
    assert sorted(p.name for p in elsewhere.iterdir()) == before  # nothing written there
    (out / "chunks").unlink()
    if moment == "unfinished":
        shutil.move(elsewhere, out / "chunks")
    _resumes(out, templates)


@pytest.mark.parametrize("moment", MOMENTS)
def test_linked_manifest_is_refused(templates, tmp_path, moment):
    out = _copy(templates, moment, tmp_path)
    elsewhere = tmp_path / "manifest-elsewhere.json"
    shutil.move(out / "manifest.json", elsewhere)
    os.symlink(elsewhere, out / "manifest.json")
    before = elsewhere.read_bytes()
    _refused(out, "manifest.json")
    assert elsewhere.read_bytes() == before
    (out / "manifest.json").unlink()
    shutil.move(elsewhere, out / "manifest.json")
    _resumes(out, templates)


# --- store format 2 (no records) -----------------------------------------------------------------
def _as_format_2(out: Path) -> None:
    doc = json.loads((out / "manifest.json").read_text())
    doc["format_version"] = 2
    doc.pop("chunk_files")
    doc.pop("tables", None)
    (out / "manifest.json").write_text(json.dumps(doc, indent=2))


def test_format_2_complete_is_read_and_upgraded(templates, tmp_path, monkeypatch):
    out = _copy(templates, "complete", tmp_path)
    _as_format_2(out)
    assert status(out)["state"] == "complete"
    assert_same_store(templates["reference"], out)
    monkeypatch.setattr(runner, "compute_chunk", None)  # nothing is to be computed
    summary = run_sweep(experiment(), out, progress=False)
    assert summary.runs_ran == 0 and summary.repaired == ()
    doc = json.loads((out / "manifest.json").read_text())
    assert doc["format_version"] == 3 and set(doc["tables"]) == {"runs.parquet", "cycles.parquet"}
    assert_same_store(templates["reference"], out)


def test_format_2_foreign_table_and_unfinished_chunks(templates, tmp_path):
    out = _copy(templates, "complete", tmp_path)
    _as_format_2(out)
    table = pq.read_table(out / "runs.parquet").slice(0, 2).replace_schema_metadata(None)
    pq.write_table(table, out / "runs.parquet")
    _named(out, "runs.parquet", "holds 2 runs")
    _resumes(out, templates, "runs.parquet")
    out2 = _copy(templates, "unfinished", tmp_path / "u")
    _as_format_2(out2)
    info = status(out2)
    assert info["runs_done"] == 0 and "store format 2" in info["problems"][0]
    with pytest.raises(DamagedStoreError, match="store format 2"):
        load(out2)
    _resumes(out2, templates, "chunks")


# --- the command line ----------------------------------------------------------------------------
EXPERIMENT_FILE = """
name = "small"
[run]
controller = "tacit"
load_kg = 0.5
duration_s = 2.0
[sweep]
"gains.k" = [20.0]
"gains.C" = [0.05, 0.15, 0.3]
load_kg = [0.0, 1.0]
"""


def test_command_line_status_names_and_resume_recomputes(templates, tmp_path, capsys):
    out = _copy(templates, "complete", tmp_path)
    (out / "runs.parquet").unlink()
    assert main(["sweep", "--status", str(out)]) == 2  # a damaged store is not a success
    text = capsys.readouterr().out
    assert "damaged" in text and f"{str(out / 'runs.parquet')!r} is missing" in text
    assert "runs    0 of 6" in text
    path = tmp_path / "small.toml"
    path.write_text(textwrap.dedent(EXPERIMENT_FILE))
    assert main(["sweep", str(path), "--out", str(out), "--threads", "1"]) == 0
    text = capsys.readouterr().out
    assert "6 of 6 runs stored" in text and "computed again" in text and "runs.parquet" in text
    assert_same_store(templates["reference"], out)
    doc = json.loads((out / "manifest.json").read_text())
    doc["chunk_size"] = 0
    (out / "manifest.json").write_text(json.dumps(doc))
    assert main(["sweep", "--status", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("tacitarm: error: ") and "chunk_size must be an integer >= 1" in err
    assert "Traceback" not in err and "ArrowInvalid" not in err


# --- Dask ----------------------------------------------------------------------------------------
@pytest.mark.slow
def test_dask_resume_recomputes_a_truncated_chunk(templates, tmp_path):
    pytest.importorskip("distributed")
    out = _copy(templates, "unfinished", tmp_path)
    path = out / "chunks/runs-00001.arrow"
    path.write_bytes(path.read_bytes()[:64])
    summary = run_sweep(experiment(), out, workers=1, threads=1, progress=False)
    assert summary.where == "LocalCluster(1)" and summary.runs_ran == 4
    assert any(str(path) in r for r in summary.repaired)
    assert_same_store(templates["reference"], out)
