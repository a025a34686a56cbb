"""Sweeps on Dask: a ``LocalCluster`` of worker processes, or an existing cluster.

:func:`run_chunks` sends each chunk of a sweep to the workers as one task,
:func:`tacitarm.sweeps.runner.compute_chunk` on the chunk's run specs, and
hands each result back to the client as it arrives; the client writes it
into the store. A chunk is a pure function of its specs, so a worker that
dies mid-chunk loses nothing: the scheduler reruns the task elsewhere, and
a task that raised is resubmitted ``retries`` times.

Before any chunk, the client checks that every worker has the client's
``tacitarm.__version__`` (and every result carries the version of the
worker that computed it), and registers a worker plugin that compiles the
simulation loop once on each worker (a one-run chunk of the sweep's first
run), current and future workers alike, so no chunk pays for compilation
or for the first imports.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from tacitarm._validation import ParameterError
from tacitarm._version import __version__

__all__ = ["WarmUp", "check_versions", "run_chunks"]

log = logging.getLogger(__name__)

#: How long the client tries to reach the scheduler [s].
CONNECT_TIMEOUT_S = 30.0


def _distributed():
    try:
        import distributed
    except ImportError as exc:  # pragma: no cover - in the sweeps extra
        raise ImportError(
            "workers= and scheduler= need dask.distributed: pip install 'tacitarm[sweeps]'"
        ) from exc
    return distributed


def _worker_info() -> dict[str, Any]:
    return {"tacitarm": __version__, "pid": os.getpid(), "cpus": os.cpu_count()}


def check_versions(client: Any) -> dict[str, dict[str, Any]]:
    """Raise :class:`RuntimeError` unless every worker runs the client's tacitarm version.

    Parameters
    ----------
    client : distributed.Client

    Returns
    -------
    dict
        Per worker address: ``tacitarm`` (its version), ``pid`` and ``cpus``.
    """
    info = client.run(_worker_info)
    if not info:
        raise RuntimeError(f"the Dask cluster at {client.scheduler.address} has no workers")
    wrong = {a: i["tacitarm"] for a, i in info.items() if i["tacitarm"] != __version__}
    if wrong:
        listed = ", ".join(f"{a} has {ver}" for a, ver in sorted(wrong.items()))
        raise RuntimeError(
            f"the client runs tacitarm {__version__}, but {len(wrong)} of "
            f"{len(info)} Dask workers do not: {listed}; install the same tacitarm version "
            "on every worker"
        )
    return info


try:
    from distributed.diagnostics.plugin import WorkerPlugin as _WorkerPluginBase
except ImportError:  # pragma: no cover
    _WorkerPluginBase = object  # type: ignore[assignment,misc]


class WarmUp(_WorkerPluginBase):  # type: ignore[misc,valid-type]
    """A worker plugin that compiles the simulation loop once, when the worker starts.

    Parameters
    ----------
    spec : mapping
        One resolved run table of the sweep (its first run).
    build_run : callable
        ``spec -> tacitarm.Run``.
    threads : int, optional
        numba threads for the warm-up batch.
    """

    name = "tacitarm-warm-up"

    def __init__(
        self,
        spec: Mapping[str, Any],
        build_run: Callable[[Mapping[str, Any]], Any],
        threads: int | None = None,
        compute: Callable[..., Any] | None = None,
    ) -> None:
        self.compute = compute
        self.spec = spec
        self.build_run = build_run
        self.threads = threads
        self.seconds: float | None = None  # how long the warm-up took on this worker [s]

    def setup(self, worker: Any = None) -> None:
        """Compile (or load from the disk cache) the loop of the sweep's first run.

        The first run goes, twice, through a whole chunk, so the worker
        also imports and warms what a chunk needs besides the loop (pyarrow,
        the classifier) before the first real chunk arrives. Two runs, because
        a batch of two or more runs its runs in lock step
        (:data:`tacitarm.simulation._codegen.LANES`), with another loop than a
        batch of one; only a last chunk of one run compiles that one.
        """
        t0 = time.perf_counter()
        try:
            if self.compute is None:
                return
            self.compute(-1, [0, 1], [self.spec, self.spec], self.build_run, self.threads, True)
            self.seconds = time.perf_counter() - t0
        except Exception:  # the chunk will report it properly
            log.warning("tacitarm warm-up on %s failed", worker, exc_info=True)


def _threads_per_process(workers: int) -> int:
    return max(1, (os.cpu_count() or 1) // workers)


def run_chunks(
    tasks: Iterable[tuple[int, Any, list]],
    store: Callable[[Any], None],
    *,
    compute: Callable[..., Any],
    build_run: Callable[[Mapping[str, Any]], Any],
    warm_spec: Mapping[str, Any],
    workers: int | None = None,
    scheduler: str | None = None,
    threads: int | None = None,
    retries: int = 2,
    key_prefix: str = "tacitarm-chunk",
) -> tuple[str, float, float]:
    """Compute chunks on Dask workers and ``store`` each result in the client as it arrives.

    Parameters
    ----------
    tasks : iterable of (int, sequence of int, list of mapping)
        ``(chunk index, run indices, run specs)`` of the chunks to compute.
    store : callable
        Called in this process with each :class:`~tacitarm.sweeps.runner.ChunkResult`.
    compute : callable
        What computes a chunk on a worker (:func:`tacitarm.sweeps.runner.compute_chunk`),
        called as ``compute(index, ids, specs, build_run, threads, True)``; importable on
        the workers.
    build_run : callable
        ``spec -> tacitarm.Run``; must be importable (or picklable) on the workers.
    warm_spec : mapping
        The spec the workers compile with once (:class:`WarmUp`).
    workers : int, optional
        Start a ``LocalCluster`` of this many worker processes, one Dask
        thread each, for this call.
    scheduler : str, optional
        The address of a running scheduler, ``"tcp://HOST:PORT"``.
    threads : int, optional
        numba threads per chunk (default: cores / ``workers`` on a
        ``LocalCluster``, the worker's numba setting on a cluster).
    retries : int
        Resubmissions of a chunk whose task raised.
    key_prefix : str
        Dask keys are ``f"{key_prefix}-{index:05d}"``.

    Returns
    -------
    where : str
        Where it ran: ``"LocalCluster(N)"`` or the scheduler's address.
    setup_s : float
        Seconds from the call to the first chunk sent (cluster start,
        version check, warm-up).
    teardown_s : float
        Seconds from the last chunk stored to the return (closing the client
        and the ``LocalCluster``).
    """

    t0 = time.perf_counter()
    distributed = _distributed()

    if (workers is None) == (scheduler is None):
        raise ParameterError(
            f"give exactly one of workers and scheduler, got workers={workers!r}, "
            f"scheduler={scheduler!r}"
        )
    cluster = None
    t_last = None
    if workers is not None:
        if threads is None:
            threads = _threads_per_process(workers)
        cluster = distributed.LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",
            silence_logs=logging.WARNING,
        )
        where = f"LocalCluster({workers})"
        address = cluster.scheduler_address
    else:
        where = address = str(scheduler)
    try:
        try:
            client = distributed.Client(
                address, timeout=f"{CONNECT_TIMEOUT_S}s", set_as_default=False
            )
        except (OSError, TimeoutError) as exc:
            raise RuntimeError(f"cannot reach the Dask scheduler at {address!r}: {exc}") from None
        with client:
            check_versions(client)
            client.register_plugin(
                WarmUp(warm_spec, build_run, threads, compute), name=WarmUp.name
            )
            setup_s = time.perf_counter() - t0
            futures = [
                client.submit(
                    compute,
                    index,
                    list(ids),
                    specs,
                    build_run,
                    threads,
                    True,  # the specs were resolved here, by the same version (checked above)
                    key=f"{key_prefix}-{index:05d}",
                    retries=retries,
                    pure=False,
                )
                for index, ids, specs in tasks
            ]
            try:
                for future in distributed.as_completed(futures, loop=client.loop):
                    result = future.result()
                    future.release()
                    store(result)
                t_last = time.perf_counter()
            finally:
                client.cancel([f for f in futures if not f.done()])
    finally:
        if cluster is not None:
            cluster.close()
    end = time.perf_counter()
    return where, setup_s, end - (end if t_last is None else t_last)
