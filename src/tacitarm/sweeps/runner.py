"""Run a sweep into a resumable store: :func:`run_sweep`.

The runs of an experiment (``experiment.specs()``, in its order) are cut
into chunks of ``chunk_size`` runs; chunk ``c`` holds runs ``c *
chunk_size`` onwards. Each chunk is a pure function of the experiment and
its index (:func:`compute_chunk`): its runs go through
:func:`tacitarm.simulate_batch` with ``record="cycles"``, which gives the
same bits for a run whatever batch it is in, so the stored values do not
depend on the chunk size, the threads or the machine that ran the chunk.
The process that called :func:`run_sweep` writes every chunk
(:mod:`tacitarm.sweeps.store`); with Dask (:mod:`tacitarm.sweeps.distributed`)
the workers compute and the client writes, so the store stays consistent.

Every chunk the sweep writes is recorded in the manifest with the SHA-256
of its files; a resumed sweep keeps only the chunks (and consolidated
tables) that match their records, and computes the others again
(:mod:`tacitarm.sweeps.store`, "Verification").

Each run is classified with :func:`tacitarm.sweeps.classify.classify_run`.
A run that cannot be run at all (its parameters fail validation, for example
a step too large for its gains) is stored with status and class
``"invalid"`` and the error as its reason; the other runs go on.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numba

from tacitarm import _validation as v
from tacitarm._progress import Progress
from tacitarm._validation import ParameterError
from tacitarm._version import __version__
from tacitarm.spec import check_sweep
from tacitarm.sweeps import distributed
from tacitarm.sweeps import store as st
from tacitarm.sweeps._sweep_folder import (
    _builder,
    _check_folder,
    _experiment_document,
    _open,
    _refuse_foreign,
)
from tacitarm.sweeps.chunk import ChunkResult, PluginBuilder, _SweptColumns, compute_chunk

__all__ = ["ChunkResult", "PluginBuilder", "SweepSummary", "compute_chunk", "run_sweep"]

log = logging.getLogger(__name__)

#: Seconds between two plain progress lines when stderr is not a terminal.
LINE_INTERVAL_S = 5.0


def sweep_progress(progress: Any, total: int, initial: int, label: str, **kwargs: Any) -> Progress:
    """The one progress reporter of the package (``Progress``), counting a sweep's runs.

    Parameters
    ----------
    progress : None, bool, str or callable
        As for :func:`run_sweep`.
    total, initial : int
        Runs in all, and runs already stored (a resumed sweep).
    label : str
        The prefix of its lines (``"sweep NAME"``).
    **kwargs
        Passed on (``stream``, ``interval``; a line at most every
        :data:`LINE_INTERVAL_S` by default).

    Raises
    ------
    tacitarm.ParameterError
        For a ``progress`` that is none of the above, naming it.
    """
    kwargs.setdefault("interval", LINE_INTERVAL_S)
    try:
        return Progress(
            total,
            mode=progress,
            unit="run",
            label=label,
            initial=initial,
            closed_ok=True,
            **kwargs,
        )
    except ValueError as exc:  # the reporter's own message names the value and what is allowed
        raise ParameterError(str(exc)) from None


# --- the sweep -------------------------------------------------------------------------------
@dataclasses.dataclass
class SweepSummary:
    """What :func:`run_sweep` returns.

    Attributes
    ----------
    out_dir : pathlib.Path
        The sweep folder.
    name : str
        The experiment's name.
    runs_total : int
        Runs in the experiment.
    runs_done : int
        Runs stored (all of them once the sweep is complete).
    runs_ran : int
        Runs computed by this call (the rest were already stored).
    chunks_total, chunks_ran : int
        Chunks in all and computed by this call.
    chunk_size : int
        Runs per chunk.
    resumed : bool
        Whether the folder already held part of this sweep.
    complete : bool
        Whether the sweep is complete (consolidated).
    wall_s : float
        Wall time of this call [s].
    sim_s : float
        Time spent in :func:`tacitarm.simulate_batch`, summed over chunks [s].
    compute_s : float
        Time spent computing chunks (building runs, simulating, tables and
        classes), summed over chunks [s].
    write_s : float
        Time the writing process spent storing chunks and consolidating [s].
    setup_s : float
        With Dask: time to import ``dask.distributed`` (the first time in a
        process), start or reach the cluster, check versions and warm the
        workers, before the first chunk was sent [s].
    teardown_s : float
        With Dask: time to close the client (and the ``LocalCluster``) [s].
    where : str
        ``"local"``, ``"LocalCluster(N)"`` or the scheduler's address.
    statuses, classes : dict
        Counts of the stored runs by status and by class.
    repaired : tuple of str
        What this call found missing, damaged or not this sweep's in the
        folder (each file named with what was wrong) and computed again.
    """

    out_dir: Path
    name: str
    runs_total: int
    runs_done: int
    runs_ran: int
    chunks_total: int
    chunks_ran: int
    chunk_size: int
    resumed: bool
    complete: bool
    wall_s: float
    sim_s: float
    compute_s: float
    write_s: float
    setup_s: float
    teardown_s: float
    where: str
    statuses: dict[str, int]
    classes: dict[str, int]
    repaired: tuple[str, ...] = ()

    def __str__(self) -> str:
        parts = [
            f"sweep {self.name!r}: {self.runs_done} of {self.runs_total} runs stored in "
            f"{self.out_dir}",
            f"({self.runs_ran} run{'s' * (self.runs_ran != 1)} now in {self.wall_s:.1f} s "
            f"on {self.where}"
            + (
                f", resumed with {self.runs_done - self.runs_ran} already stored)"
                if self.resumed and self.runs_done > self.runs_ran
                else ")"
            ),
        ]
        if self.classes:
            parts.append("classes: " + ", ".join(f"{k} {v}" for k, v in self.classes.items()))
        if self.repaired:
            n = len(self.repaired)
            shown = "; ".join(self.repaired[:6]) + (" ..." if n > 6 else "")
            parts.append(f"(computed again what was missing or damaged, {n} file"
                         f"{'s' * (n != 1)}: {shown})")  # fmt: skip
        return " ".join(parts)


def run_sweep(
    experiment: Any,
    out_dir: str | os.PathLike[str],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    threads: int | None = None,
    chunk_size: int | None = None,
    progress: Any = None,
    retries: int = 2,
    security: Any = None,
) -> SweepSummary:
    """Run every run of ``experiment`` into the store ``out_dir``, resuming if it is there.

    Parameters
    ----------
    experiment : Experiment
        What :func:`tacitarm.spec.load_experiment` returns (or an
        object with the same ``name``, ``run``, ``specs()``,
        ``swept_columns()``, ``swept_values(i)`` and ``digest()``).
    out_dir : str or path-like
        The sweep folder: created if missing; a folder holding part of this
        sweep is resumed (its complete chunks are kept, each checked against
        the manifest's record of it; a chunk or table that is missing,
        damaged or not this sweep's is named in a warning and in
        :attr:`SweepSummary.repaired`, and computed again); one holding
        another experiment is refused with what changed.
    workers : int, optional
        Start a Dask ``LocalCluster`` of this many worker processes.
    scheduler : str, optional
        Address of a running Dask scheduler (``"tcp://HOST:PORT"``, or
        ``"tls://HOST:PORT"`` with ``security``) to send the chunks to. At
        most one of ``workers`` and ``scheduler``.
    threads : int, optional
        numba threads per chunk (default: all cores locally; on a
        ``LocalCluster``, the cores divided by ``workers``; on a cluster,
        each worker's numba setting).
    chunk_size : int, optional
        Runs per chunk (default: :func:`~tacitarm.sweeps.chunk.default_chunk_size`, ``local`` when
        neither ``workers`` nor ``scheduler`` is given; on resume, the
        folder's, and another value is refused).
    progress : None, bool, str or callable
        ``None``/``True``/``"auto"``: a tqdm bar when stderr is a terminal,
        else a plain line every few seconds; ``"bar"``, ``"lines"``,
        ``False``/``"off"``; or ``callable(done, total)`` called after each
        chunk is stored.
    retries : int
        With Dask: times a chunk whose task raised is resubmitted (a chunk
        whose worker died is rerun by the scheduler in any case).
    security : tacitarm.sweeps.distributed.TLSFiles or distributed.security.Security, optional
        With Dask: the client's TLS credentials (cluster CA, certificate, key)
        for ``scheduler="tls://HOST:PORT"``, needed unless Dask's configuration
        gives them (``distributed.comm.tls.*``); with ``workers``, the
        ``LocalCluster`` then runs on TLS too. An unsecured scheduler lets
        anyone who reaches it run code here and on the workers: see
        :mod:`tacitarm.sweeps.distributed`, "Trust model".

    Returns
    -------
    SweepSummary

    Raises
    ------
    tacitarm.sweeps.store.StoreError
        ``out_dir`` holds another experiment or version, is locked by another
        sweep, has an impossible manifest (its key named), or its ``.lock``,
        ``manifest.json`` or ``chunks`` is a symbolic link (named).
    tacitarm.sweeps.store.DamagedStoreError
        A file changed under the sweep after it was checked (named): the
        sweep ends with this error rather than with wrong tables.
    """
    if workers is not None:
        workers = v.integer("workers", workers, minimum=1)
    if threads is not None:
        threads = v.integer("threads", threads, minimum=1)
        if workers is None and scheduler is None and threads > numba.config.NUMBA_NUM_THREADS:
            # an option of this machine, checked before any work: never a run's result
            raise v.MachineError(
                f"threads must be at most {numba.config.NUMBA_NUM_THREADS} on this machine "
                f"(its cores), got {threads}"
            )
        if workers is not None and threads * workers > 4 * (os.cpu_count() or 1):
            raise v.MachineError(
                f"threads ({threads}) times workers ({workers}) must be at most four times "
                f"this machine's {os.cpu_count()} cores, got {threads * workers}"
            )
    if chunk_size is not None:
        chunk_size = v.integer("chunk_size", chunk_size, minimum=1)
    retries = v.integer("retries", retries, minimum=0)
    if scheduler is not None and not isinstance(scheduler, str):
        raise ParameterError(f"scheduler must be an address string, got {scheduler!r}")
    if workers is not None and scheduler is not None:
        raise ParameterError(
            f"give workers (a LocalCluster) or scheduler (an existing cluster), not both: "
            f"got workers={workers!r} and scheduler={scheduler!r}"
        )
    t0 = time.perf_counter()
    specs = list(experiment.specs())
    check_sweep(specs)  # before anything is written
    root = Path(out_dir)
    if root.exists() and not root.is_dir():
        raise st.StoreError(f"out_dir {str(root)!r} exists and is not a folder")
    if root.is_dir():
        st.check_own_paths(root)  # no link for a lock, a manifest or the chunks
        if not os.path.lexists(root / st.MANIFEST):
            _refuse_foreign(root)  # before the lock file and the clean-up touch it
    if scheduler is not None:
        # a scheduler that is not there (or not Dask) is refused before the store is made
        distributed.check_reachable(scheduler, security)
    try:
        root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise st.StoreError(f"out_dir {str(root)!r} cannot be created: {exc}") from None
    total = len(specs)
    version = __version__
    document = _experiment_document(experiment)
    build = _builder(experiment)
    with st.locked(root):
        st.remove_temporaries(root)
        local = workers is None and scheduler is None
        manifest, resumed = _open(root, experiment, total, chunk_size, document, version, local)
        manifest, done, repaired = _check_folder(root, manifest)
        size = int(manifest["chunk_size"])
        n_chunks = int(manifest["chunks"])
        pending = [c for c in range(n_chunks) if c not in done]
        runs_before = sum(len(st.chunk_runs(manifest, c)) for c in done)
        swept = _SweptColumns(experiment, total) if pending else None
        where = "local"
        sim_s = compute_s = write_s = setup_s = teardown_s = 0.0
        ran = 0
        bar = sweep_progress(progress, total, runs_before, f"sweep {experiment.name}")
        bar.start()
        try:

            def tasks() -> Iterable[tuple[int, range, list]]:
                for c in pending:
                    ids = st.chunk_runs(manifest, c)
                    yield c, ids, [specs[i] for i in ids]

            def store(result: ChunkResult) -> None:
                nonlocal sim_s, compute_s, write_s, ran
                tw = time.perf_counter()
                if result.version != version:
                    raise RuntimeError(
                        f"chunk {result.index} was computed by tacitarm {result.version}, "
                        f"this client is tacitarm {version}: install the same version everywhere"
                    )
                ids = st.chunk_runs(manifest, result.index)
                assert swept is not None
                record = st.write_chunk(
                    root,
                    result.index,
                    swept.add_to(result.runs, ids),
                    result.cycles,
                    digest=str(manifest["digest"]),
                    run_ids=ids,
                )
                st.record_chunk(root, manifest, result.index, record)
                sim_s += result.sim_s
                compute_s += result.total_s
                ran += len(ids)
                write_s += time.perf_counter() - tw
                bar.update(len(ids))

            if pending:
                if workers is None and scheduler is None:
                    for c, ids, chunk_specs in tasks():
                        # the tables come from experiment.specs(), resolved in this process
                        store(compute_chunk(c, list(ids), chunk_specs, build, threads, True))
                else:
                    where, setup_s, teardown_s = distributed.run_chunks(
                        tasks(),
                        store,
                        compute=compute_chunk,
                        build_run=build,
                        warm_spec=specs[0],
                        workers=workers,
                        scheduler=scheduler,
                        security=security,
                        threads=threads,
                        retries=retries,
                        key_prefix=f"tacitarm-{manifest['digest'][:12]}",
                        probe=False,  # checked above, before the store was made
                    )
        finally:
            bar.close(summary=True)
        if not manifest.get("complete"):
            if st.recorded_chunks(manifest) != set(range(n_chunks)):
                raise RuntimeError(f"not every chunk of {str(root)!r} was stored")  # a bug
            tw = time.perf_counter()
            st.consolidate(root, manifest)  # checks every chunk file as it reads it
            write_s += time.perf_counter() - tw
        elif os.path.lexists(root / st.CHUNKS):
            st.remove_chunks(root)  # killed after consolidating, before cleaning up
    info = st.status(root)
    if info["problems"] or not info["complete"] or info["runs_done"] != total:
        # never a success with wrong tables (something changed the folder meanwhile)
        raise st.DamagedStoreError(
            root,
            info["problems"]
            or [f"{str(root)!r} holds {info['runs_done']} of {total} runs after the sweep"],
        )
    summary = SweepSummary(
        out_dir=root,
        name=str(experiment.name),
        runs_total=total,
        runs_done=info["runs_done"],
        runs_ran=ran,
        chunks_total=n_chunks,
        chunks_ran=len(pending),
        chunk_size=size,
        resumed=resumed,
        complete=info["complete"],
        wall_s=time.perf_counter() - t0,
        sim_s=sim_s,
        compute_s=compute_s,
        write_s=write_s,
        setup_s=setup_s,
        teardown_s=teardown_s,
        where=where,
        statuses=info["statuses"],
        classes=info["classes"],
        repaired=tuple(repaired),
    )
    log.info("%s", summary)
    return summary
