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

Trust model
-----------
Dask's scheduler, workers and clients exchange pickled Python objects, and
unpickling runs code. Whoever can open a connection to an unsecured
scheduler (``tcp://``) can therefore run any code, as the user who started
them, on every worker (``client.run``, a replaced
:func:`~tacitarm.sweeps.runner.compute_chunk` that stores wrong numbers) and
in the process that runs the sweep (a "chunk result" that runs a command
when it is unpickled). Nothing in tacitarm can check this afterwards: a
``tcp://`` cluster is only as safe as its network.

- ``workers=N`` (a ``LocalCluster``) binds the scheduler, the workers and
  their nannies to ``127.0.0.1`` only and serves no dashboard: nothing
  listens on another interface. Other users *of the same machine* can still
  reach ``127.0.0.1``; on a shared machine pass ``security`` too, and the
  local cluster runs on ``tls://`` with those certificates.
- ``scheduler="tcp://HOST:PORT"`` (or ``"HOST:PORT"``) is for a network that
  only you can reach (one machine, an SSH tunnel, a private cluster network).
- Beyond that use ``scheduler="tls://HOST:PORT"`` with mutual TLS: one
  certificate authority (CA) for the cluster, and a certificate and key
  signed by it for the scheduler, for every worker and for this client.
  Every side then proves itself to the other, and a peer without a
  certificate of that CA is refused before any message is read. Anyone who
  holds such a certificate and key is trusted as fully as you: use a CA of
  your own for the cluster (not a public one), and keep the keys readable
  only by you (``chmod 600``).

Setting up mutual TLS, for example with ``openssl`` (one certificate for
every role is allowed; a certificate each is better)::

    openssl req -x509 -newkey rsa:3072 -nodes -days 365 -subj /CN=my-dask-ca \\
        -keyout ca.key -out ca.pem
    openssl req -newkey rsa:3072 -nodes -subj /CN=dask -keyout node.key -out node.csr
    openssl x509 -req -days 365 -in node.csr -CA ca.pem -CAkey ca.key \\
        -CAcreateserial -out node.pem

    dask scheduler --host HOST --port 8786 \\
        --no-dashboard --dashboard-address 127.0.0.1:0 \\
        --tls-ca-file ca.pem --tls-cert node.pem --tls-key node.key
    dask worker tls://HOST:8786 --no-dashboard --dashboard-address 127.0.0.1:0 \\
        --tls-ca-file ca.pem --tls-cert node.pem --tls-key node.key

and in Python ``run_sweep(..., scheduler="tls://HOST:8786",
security=TLSFiles("ca.pem", "node.pem", "node.key"))``. (``--no-dashboard``
alone still leaves Dask's HTTP server, with worker information, JSON state
and metrics and without authentication, on every interface at port 8787:
``--dashboard-address 127.0.0.1:0`` keeps it on the loopback.) Instead of
``security``, Dask's own configuration may provide the files
(``distributed.comm.tls.ca-file``, ``distributed.comm.tls.client.cert`` and
``distributed.comm.tls.client.key``, in a Dask YAML file or as the
environment variables ``DASK_DISTRIBUTED__COMM__TLS__CA_FILE``,
``DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT`` and
``DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY``): with ``security=None`` a
``tls://`` scheduler is reached with ``distributed.security.Security()``,
which reads them.

The scheduler's address is checked before any connection (only ``tcp://``
and ``tls://``), and the first connection gives up after
:data:`CONNECT_TIMEOUT_S`, naming the address. Before the client connects,
:func:`check_reachable` looks once, within that time, for a scheduler's
handshake at the address: a port where something else listens (an HTTP
server, the dashboard) is refused in one line rather than crashing Dask's
client or keeping it waiting.
"""

from __future__ import annotations

import contextlib
import functools
import logging
import os
import signal
import sys
import time
from collections.abc import Callable, Iterable, Mapping
from typing import TYPE_CHECKING, Any

from tacitarm._validation import ParameterError
from tacitarm._version import __version__
from tacitarm.sweeps._cluster_security import SCHEMES as SCHEMES
from tacitarm.sweeps._cluster_security import TLS_OPTIONS as TLS_OPTIONS
from tacitarm.sweeps._cluster_security import TLSFiles, check_scheduler, cluster_security
from tacitarm.sweeps._scheduler_probe import probe_scheduler
from tacitarm.sweeps.chunk import MIN_CHUNK

if TYPE_CHECKING:
    from distributed.security import Security

__all__ = [
    "CONNECT_TIMEOUT_S",
    "TLSFiles",
    "check_reachable",
    "check_scheduler",
    "check_versions",
    "cluster_security",
    "run_chunks",
]

log = logging.getLogger(__name__)

#: How long the client tries to reach the scheduler at first, TCP and TLS handshakes
#: included, before it gives up [s]. A refused port fails after this long (Dask retries
#: until then, for a scheduler that is still starting).
CONNECT_TIMEOUT_S = 5.0


def _distributed():
    try:
        import distributed
    except ImportError as exc:  # pragma: no cover - in the sweeps extra
        raise ImportError(
            "workers= and scheduler= need dask.distributed: pip install 'tacitarm[sweeps]'"
        ) from exc
    return distributed


def _worker_info() -> dict[str, Any]:
    # the package's attribute, read now (a worker's tacitarm is the one it imported)
    version = getattr(sys.modules.get("tacitarm"), "__version__", __version__)
    return {"tacitarm": version, "pid": os.getpid(), "cpus": os.cpu_count()}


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


class _WarmUpBody:
    """A worker plugin that compiles the simulation loop once, when the worker starts.

    ``WarmUp`` is this class with Dask's ``WorkerPlugin`` as a second base, made
    the first time it is asked for (:func:`_warm_up_class`), so that importing
    tacitarm does not import Dask (about a second).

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

        The first run goes through a whole chunk, so the worker also imports
        and warms what a chunk needs besides the loop (pyarrow, the
        classifier) before the first real chunk arrives. As many copies of it
        as the smallest default chunk holds (``MIN_CHUNK``): so many runs
        advance in lock-stepped lanes, on another loop than a small batch's;
        only a last chunk of a few runs compiles the one-lane loop.
        """
        t0 = time.perf_counter()
        try:
            if self.compute is None:
                return
            k = MIN_CHUNK  # the smallest default chunk: its loop is the chunks' loop
            self.compute(-1, list(range(k)), [self.spec] * k, self.build_run, self.threads, True)
            self.seconds = time.perf_counter() - t0
        except Exception:  # the chunk will report it properly
            log.warning("tacitarm warm-up on %s failed", worker, exc_info=True)


@functools.cache
def _warm_up_class() -> type:
    """``WarmUp``: :class:`_WarmUpBody` as a Dask ``WorkerPlugin`` (one class per process)."""
    plugin = _distributed().diagnostics.plugin.WorkerPlugin
    return type(
        "WarmUp",
        (_WarmUpBody, plugin),
        {"__module__": __name__, "__qualname__": "WarmUp", "__doc__": _WarmUpBody.__doc__},
    )


def __getattr__(name: str) -> Any:
    # ``WarmUp`` on demand: a worker unpickling the plugin looks it up here
    if name == "WarmUp":
        return _warm_up_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _threads_per_process(workers: int) -> int:
    return max(1, (os.cpu_count() or 1) // workers)


def _local_cluster(distributed: Any, workers: int, security: Security | None) -> Any:
    """A ``LocalCluster`` on 127.0.0.1 only, without a dashboard (``tls://`` with ``security``).

    Dask's scheduler and workers always start an HTTP server besides their
    comms (without the dashboard it still serves worker info, JSON state,
    Prometheus metrics and a proxy); here it gets no routes and a free port on
    127.0.0.1, so it answers nothing but 404.
    """
    import dask

    no_http = {"distributed.scheduler.http.routes": [], "distributed.worker.http.routes": []}
    with dask.config.set(no_http):  # read as the scheduler and the nannies start
        return distributed.LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",  # scheduler, workers and nannies: nothing on another interface
            protocol="tls://"
            if security is not None and security.require_encryption
            else "tcp://",
            security=security,
            dashboard_address="127.0.0.1:0",  # the HTTP server's address, without routes
            scheduler_kwargs={"dashboard": False},
            worker_dashboard_address=None,
            silence_logs=logging.WARNING,
        )


def check_reachable(scheduler: str, security: TLSFiles | Security | None = None) -> None:
    """Check, before anything is written, that a Dask scheduler answers at ``scheduler``.

    The address and the credentials are checked (:func:`cluster_security`),
    then one connection looks for the scheduler's handshake within
    :data:`CONNECT_TIMEOUT_S` (see :mod:`tacitarm.sweeps._scheduler_probe`).

    Raises
    ------
    ParameterError
        A bad address or TLS setting.
    RuntimeError
        No scheduler reached in time, or a peer that does not speak Dask's
        protocol; one line naming the address.
    """
    address, sec = cluster_security(scheduler, security)
    assert address is not None
    probe_scheduler(address, sec, CONNECT_TIMEOUT_S)


def _connect(distributed: Any, address: str, security: Security | None) -> Any:
    """A ``Client`` of ``address``; a scheduler not reached in time is one line naming it."""
    import dask

    timeout = f"{CONNECT_TIMEOUT_S}s"
    try:
        with dask.config.set({"distributed.comm.timeouts.connect": timeout}):
            return distributed.Client(
                address, timeout=timeout, security=security, set_as_default=False
            )
    except (OSError, TimeoutError) as exc:
        reason = " ".join(str(exc).split()) or type(exc).__name__
        if address.startswith("tls://"):
            hint = (
                "is a TLS scheduler listening there, signed by this CA, and does it "
                "accept this certificate?"
            )
        else:
            hint = "is a scheduler listening there? (one started with TLS needs tls://)"
        raise RuntimeError(
            f"cannot reach the Dask scheduler {address!r} within {CONNECT_TIMEOUT_S:g} s "
            f"({reason}): {hint}"
        ) from None


#: Loggers (with their children) that an interrupted Dask sweep silences while it shuts down.
_SHUTDOWN_LOGGERS = ("distributed", "tornado", "asyncio")


def quiet_dask_logging() -> dict[str, int]:
    """Raise Dask's (and tornado's, asyncio's) loggers in this process above CRITICAL.

    For a shutdown after an interrupt: the scheduler and the nannies then
    log every connection the stop cuts (``broadcast ... failed``, ``Future
    exception was never retrieved``) with tracebacks. Returns the levels
    before, for :func:`restore_logging`.
    """
    names = set(_SHUTDOWN_LOGGERS)
    names.update(
        n for n in logging.root.manager.loggerDict if n.split(".", 1)[0] in _SHUTDOWN_LOGGERS
    )
    levels = {}
    for name in names:
        logger = logging.getLogger(name)
        levels[name] = logger.level
        logger.setLevel(logging.CRITICAL + 1)
    return levels


def restore_logging(levels: Mapping[str, int]) -> None:
    """Put back the levels :func:`quiet_dask_logging` replaced."""
    for name, level in levels.items():
        logging.getLogger(name).setLevel(level)


def _spec_clusters(distributed: Any) -> set[Any]:
    try:
        return set(distributed.deploy.spec.SpecCluster._instances)
    except (AttributeError, TypeError):  # pragma: no cover - another Dask
        return set()


def _close_after_interrupt(clusters: Iterable[Any]) -> None:
    """Stop the ``LocalCluster`` (one still starting, too) of an interrupted sweep, silently.

    Its worker processes are killed first (their chunks are lost either way
    and are recomputed on resume), so that none of them logs the scheduler
    going away; then the cluster is closed with this process's Dask logging
    silenced, and left out of Dask's own close at exit (which fails for a
    cluster interrupted while it started, with a traceback).
    """
    levels = quiet_dask_logging()
    try:
        for cluster in clusters:
            for nanny in list(getattr(cluster, "workers", {}).values()):
                pid = getattr(nanny, "pid", None)
                if isinstance(pid, int) and pid > 0:
                    with contextlib.suppress(OSError):
                        os.kill(pid, signal.SIGKILL)
            with contextlib.suppress(Exception):
                cluster.close(timeout=5)
            cluster.shutdown_on_close = False
    finally:
        restore_logging(levels)


def run_chunks(
    tasks: Iterable[tuple[int, Any, list]],
    store: Callable[[Any], None],
    *,
    compute: Callable[..., Any],
    build_run: Callable[[Mapping[str, Any]], Any],
    warm_spec: Mapping[str, Any],
    workers: int | None = None,
    scheduler: str | None = None,
    security: TLSFiles | Security | None = None,
    threads: int | None = None,
    retries: int = 2,
    key_prefix: str = "tacitarm-chunk",
    probe: bool = True,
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
        thread each, for this call, listening on 127.0.0.1 only, without a
        dashboard.
    scheduler : str, optional
        The address of a running scheduler: ``"tcp://HOST:PORT"`` (or
        ``"HOST:PORT"``), or ``"tls://HOST:PORT"`` for one secured with TLS
        (:func:`check_scheduler`; the module's "Trust model").
    security : TLSFiles or distributed.security.Security, optional
        This client's TLS credentials, needed with ``tls://`` unless Dask's
        configuration gives them (``distributed.comm.tls.ca-file``,
        ``distributed.comm.tls.client.cert``, ``distributed.comm.tls.client.key``).
        With ``workers``: the ``LocalCluster`` runs on ``tls://`` with them
        (a :class:`TLSFiles` certificate serves every role).
    threads : int, optional
        numba threads per chunk (default: cores / ``workers`` on a
        ``LocalCluster``, the worker's numba setting on a cluster).
    retries : int
        Resubmissions of a chunk whose task raised.
    key_prefix : str
        Dask keys are ``f"{key_prefix}-{index:05d}"``.
    probe : bool
        With ``scheduler``: first look for its handshake (:func:`check_reachable`);
        ``False`` where the caller did so already.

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

    Raises
    ------
    ParameterError
        Not exactly one of ``workers`` and ``scheduler``; a bad address or TLS
        setting (:func:`cluster_security`), before any connection.
    RuntimeError
        The scheduler was not reached within :data:`CONNECT_TIMEOUT_S` (named),
        what answers there does not speak Dask's protocol, it has no workers,
        or a worker runs another tacitarm version.
    """

    t0 = time.perf_counter()
    if (workers is None) == (scheduler is None):
        raise ParameterError(
            f"give exactly one of workers and scheduler, got workers={workers!r}, "
            f"scheduler={scheduler!r}"
        )
    address, sec = cluster_security(scheduler, security, workers=workers)
    distributed = _distributed()
    cluster = None
    t_last = None
    before = _spec_clusters(distributed)
    try:
        if workers is not None:
            if threads is None:
                threads = _threads_per_process(workers)
            cluster = _local_cluster(distributed, workers, sec)
            where = f"LocalCluster({workers})"
            address = cluster.scheduler_address
        else:
            where = str(address)
            if probe:
                probe_scheduler(address, sec, CONNECT_TIMEOUT_S)
        assert address is not None
        client = _connect(distributed, address, sec)
        with client:
            check_versions(client)
            client.register_plugin(
                _warm_up_class()(warm_spec, build_run, threads, compute), name=_WarmUpBody.name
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
    except BaseException as exc:
        if not isinstance(exc, Exception):  # Ctrl-C, SIGTERM: stop without a traceback
            started = {c for c in _spec_clusters(distributed) if c not in before}
            started.discard(cluster)
            _close_after_interrupt(([cluster] if cluster is not None else []) + list(started))
            cluster = None
        raise
    finally:
        if cluster is not None:
            cluster.close()
    end = time.perf_counter()
    return where, setup_s, end - (end if t_last is None else t_last)
