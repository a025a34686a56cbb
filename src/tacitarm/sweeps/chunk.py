"""One chunk of a sweep: its runs simulated, classified and turned into the store's tables.

:func:`compute_chunk` is a pure function of its arguments: what a Dask worker runs.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import math
import os
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from tacitarm import _validation as v
from tacitarm import spec as ex
from tacitarm._registry import UnknownPartError, load_plugins
from tacitarm._validation import ParameterError
from tacitarm._version import __version__
from tacitarm.simulation import batch
from tacitarm.simulation.batch import merge_cycle_columns
from tacitarm.spec import build_run
from tacitarm.sweeps import classify

__all__ = [
    "ChunkResult",
    "PluginBuilder",
    "classifier_name",
    "compute_chunk",
    "default_chunk_size",
]

log = logging.getLogger(__name__)

#: Default number of runs per chunk: about 16 chunks, between 128 (64 on Dask) and 256
#: runs each. Each chunk costs the store about 4 ms beyond its runs (its two files, the
#: batch's set-up, the tables): on 256 runs of the paper's 70 s on 2 threads the store
#: took 0.15 to 0.16 ms per run in chunks of 128 and 0.17 to 0.18 ms in chunks of 64
#: (back to back, benchmarks/bench_sweep.py; 0.31 to 0.38 ms in chunks of 32 in an
#: earlier session). A chunk of 128 such runs is about 0.3 s of work (of one-hour runs,
#: 17 s), so progress and a resume after a kill lose little. On Dask the chunks are
#: what the workers share, so there the smallest default is 64.
MIN_CHUNK, MIN_CHUNK_LOCAL, MAX_CHUNK, TARGET_CHUNKS = 64, 128, 256, 16
# numba's default threading layer (workqueue) must not be entered by two
# Python threads at once; a Dask worker with several threads runs one chunk
# at a time through this lock (the chunk itself is parallel over numba threads).
_SIM_LOCK = threading.Lock()


def default_chunk_size(total: int, *, local: bool = False) -> int:
    """Runs per chunk for a sweep of ``total`` runs: ``ceil(total / 16)`` within [64, 256].

    ``local=True`` (a sweep run here, not on Dask): within [128, 256].
    """
    low = MIN_CHUNK_LOCAL if local else MIN_CHUNK
    return max(low, min(MAX_CHUNK, math.ceil(max(total, 1) / TARGET_CHUNKS)))


# --- one chunk -------------------------------------------------------------------------------
@dataclasses.dataclass
class ChunkResult:
    """What :func:`compute_chunk` returns (and a Dask worker sends back).

    Attributes
    ----------
    index : int
        The chunk's index.
    runs : pyarrow.Table
        One row per run (without the swept parameters, which the writer adds).
    cycles : pyarrow.Table
        One row per run and cycle.
    version : str
        ``tacitarm.__version__`` of the process that computed it.
    sim_s : float
        Wall time of :func:`tacitarm.simulate_batch` [s].
    total_s : float
        Wall time of the whole chunk (building runs, simulating, tables) [s].
    """

    index: int
    runs: Any
    cycles: Any
    version: str
    sim_s: float
    total_s: float


def _classifier() -> tuple[Callable[..., tuple[str, str]] | None, Callable[..., dict] | None]:
    return getattr(classify, "classify_arrays", None), getattr(classify, "run_class_inputs", None)


def classifier_name() -> str:
    """``"tacitarm.sweeps.classify"`` if the classifier is importable, else ``"unclassified"``."""
    fn, _ = _classifier()
    return "tacitarm.sweeps.classify" if fn is not None else "unclassified"


def _simulate(runs: list[Any], threads: int | None):
    with _SIM_LOCK:
        return batch.simulate_batch(runs, record="cycles", threads=threads)


def compute_chunk(
    index: int,
    run_ids: Sequence[int],
    specs: Sequence[Mapping[str, Any]],
    build_run: Callable[[Mapping[str, Any]], Any],
    threads: int | None = None,
    resolved: bool = False,
) -> ChunkResult:
    """Simulate one chunk and return its tables; a pure function of its arguments.

    Parameters
    ----------
    index : int
        The chunk's index.
    run_ids : sequence of int
        The global index of each run of the chunk.
    specs : sequence of mapping
        The resolved run table of each run (``Experiment.specs()[i]``).
    build_run : callable
        ``spec -> tacitarm.Run``.
    threads : int, optional
        numba threads for :func:`tacitarm.simulate_batch` (default: numba's setting).
    resolved : bool
        The specs were resolved by this package version (a sweep's client
        sends them so): they are not checked again
        (:func:`tacitarm.spec.trust_resolved`).

    Returns
    -------
    ChunkResult
    """
    import pyarrow as pa

    t0 = time.perf_counter()
    if len(run_ids) != len(specs):
        raise ParameterError(f"run_ids has {len(run_ids)} entries, specs {len(specs)}")
    if resolved:
        if build_run is ex.build_run:
            # the package's own builder takes the tables as they are (no memo lookup)
            build_run = functools.partial(ex.build_run, resolved=True)
        elif isinstance(build_run, PluginBuilder):
            build_run = dataclasses.replace(build_run, resolved=True)
        else:  # another builder may resolve them: it finds them checked
            ex.trust_resolved(specs)
    built: list[Any] = []
    errors: dict[int, str] = {}
    for k, spec in enumerate(specs):
        try:
            built.append(build_run(spec))
        except UnknownPartError as exc:
            if resolved:  # the client knew the part: this machine lacks its plugin
                raise v.MachineError(
                    f"chunk {index}: {exc}; the part was registered where the sweep started "
                    "but not here: install its plugin module on every worker"
                ) from exc
            built.append(None)
            errors[k] = str(exc)
        except ParameterError as exc:
            built.append(None)
            errors[k] = str(exc)
    ok_idx = [k for k, r in enumerate(built) if r is not None]
    statuses: dict[int, dict[str, Any]] = {}
    parts: list[dict[str, Any]] = []
    t_sim = time.perf_counter()
    sim_s = 0.0
    ids = np.asarray(run_ids, dtype=np.int64)

    def take(batch, ks: list[int]) -> None:
        cols = batch.cycle_columns()
        if cols:
            cols["run"] = ids[np.asarray(ks, dtype=np.int64)][cols["run"]]
            parts.append(cols)
        for j, k in enumerate(ks):
            statuses[k] = dict(batch.status[j])
            statuses[k]["final_q"] = np.asarray(batch.final_q[j], dtype=float)

    try:
        t_sim = time.perf_counter()
        batch = _simulate([built[k] for k in ok_idx], threads) if ok_idx else None
        sim_s += time.perf_counter() - t_sim
        if batch is not None:
            take(batch, ok_idx)
    except v.MachineError:
        raise  # the machine's, not the runs': never stored as their result
    except ParameterError:
        # one run's parameters are refused (e.g. a step too large for its gains):
        # run them one by one (same bits) and store the refused ones as invalid
        sim_s += time.perf_counter() - t_sim
        for k in ok_idx:
            try:
                t_sim = time.perf_counter()
                one = _simulate([built[k]], threads)
                sim_s += time.perf_counter() - t_sim
            except v.MachineError:
                raise
            except ParameterError as exc:
                errors[k] = str(exc).removeprefix("runs[0]: ")
                continue
            take(one, [k])
    cycles = merge_cycle_columns(parts)  # sorted by run, then cycle
    classify, inputs = _classifier()
    metric_cols = [c for c in cycles if c not in ("run", "cycle")]
    spans: dict[int, tuple[int, int]] = {}
    err_all = energy_all = None
    if cycles:
        rc = cycles["run"]
        starts = np.flatnonzero(np.r_[True, rc[1:] != rc[:-1]])
        ends = np.r_[starts[1:], rc.shape[0]]
        spans = {int(rc[i]): (int(i), int(j)) for i, j in zip(starts, ends, strict=True)}
        err_all = np.asarray(cycles["error_rms_m"], dtype=float)
        energy_all = np.asarray(cycles["energy_j"], dtype=float)
    n = len(run_ids)
    fixed: dict[str, list[Any]] = {name: [] for name, _ in _FIXED}
    last = np.full(n, -1, dtype=np.int64)
    joints: dict[str, np.ndarray] = {}
    geometry: dict[tuple[int, int], dict[str, float]] = {}  # arm and task objects are shared
    empty = np.empty(0)
    for k, rid in enumerate(run_ids):
        if k in errors:
            values = (int(rid), "invalid", "invalid", errors[k], errors[k], None, 0.0, 0, None)
        else:
            s = statuses[k]
            lo, hi = spans.get(int(rid), (0, 0))
            if hi > lo:
                last[k] = hi - 1
            run = built[k]
            if classify is None:
                cls, why = "unclassified", "tacitarm.sweeps.classify is not available"
            else:
                key = (id(run.arm), id(run.task))
                if key not in geometry:
                    geometry[key] = inputs(run) if inputs is not None else {}
                plain = {name: val for name, val in s.items() if name != "final_q"}
                if err_all is not None and energy_all is not None:
                    cls, why = classify(err_all[lo:hi], energy_all[lo:hi], plain, **geometry[key])
                else:
                    cls, why = classify(empty, empty, plain, **geometry[key])
            values = (
                int(rid),
                s["status"],
                cls,
                why,
                s.get("reason") or "",
                s.get("joint"),
                float(s["t_stop_s"]),
                hi - lo,
                s.get("path"),
            )
            q = s["final_q"]
            for j, name in enumerate(run.arm.joint_names):
                col = joints.setdefault(f"final_q_{name}_rad", np.full(n, np.nan))
                col[k] = q[j]
        for (name, _), value in zip(_FIXED, values, strict=True):
            fixed[name].append(value)
    runs_table = _runs_arrow(fixed, cycles, metric_cols, last, joints)
    if cycles:
        cycles_table = pa.table({c: pa.array(col) for c, col in cycles.items()})
    else:
        cycles_table = pa.table(
            {"run": pa.array([], pa.int64()), "cycle": pa.array([], pa.int64())}
        )
    return ChunkResult(
        index=int(index),
        runs=runs_table,
        cycles=cycles_table,
        version=__version__,
        sim_s=sim_s,
        total_s=time.perf_counter() - t0,
    )


_FIXED = (
    ("run", "int64"),
    ("status", "string"),
    ("class", "string"),
    ("reason", "string"),
    ("status_reason", "string"),
    ("joint", "string"),
    ("t_stop_s", "float64"),
    ("n_cycles", "int64"),
    ("path", "string"),
)  # then the last cycle's metrics and the final posture, float64


def _runs_arrow(fixed, cycles, metric_cols, last, joints):
    """The runs table with fixed types (so every chunk has the same schema)."""
    import pyarrow as pa

    cols = {name: pa.array(fixed[name], type=getattr(pa, typ)()) for name, typ in _FIXED}
    has = last >= 0
    for c in metric_cols:
        src = np.asarray(cycles[c], dtype=float)
        out = np.full(last.shape[0], np.nan)
        out[has] = src[last[has]]
        cols[c] = pa.array(out, type=pa.float64())
    for name, values in joints.items():
        cols[name] = pa.array(values, type=pa.float64())
    return pa.table(cols)


# --- swept columns ---------------------------------------------------------------------------
def _swept_type(values: list[Any]):
    """One arrow type for a swept column over the whole experiment."""
    import pyarrow as pa

    kinds = {type(v) for v in values if v is not None}
    if not kinds:
        return pa.null(), lambda v: v
    if kinds <= {bool}:
        return pa.bool_(), bool
    if kinds <= {int}:
        return pa.int64(), int
    if kinds <= {int, float}:
        return pa.float64(), float
    if kinds <= {str}:
        return pa.string(), str
    return pa.string(), lambda v: None if v is None else repr(v)


class _SweptColumns:
    """The swept parameters of every run, typed over the whole experiment."""

    def __init__(self, experiment: Any, total: int) -> None:
        self.names = list(experiment.swept_columns()) if total else []
        values = [experiment.swept_values(i) for i in range(total)] if self.names else []
        self.values = values
        self.types = {}
        for name in self.names:
            column = [_plain(v.get(name)) for v in values]
            self.types[name] = _swept_type(column)

    def add_to(self, table, run_ids: range):
        import pyarrow as pa

        for pos, name in enumerate(self.names):
            typ, conv = self.types[name]
            col = [self.values[i].get(name) for i in run_ids]
            arr = pa.array([None if v is None else conv(_plain(v)) for v in col], type=typ)
            table = table.add_column(1 + pos, name, arr)
        return table


def _plain(v: Any) -> Any:
    return v.item() if isinstance(v, np.generic) else v


@dataclasses.dataclass(frozen=True)
class PluginBuilder:
    """``spec -> Run`` for an experiment with plugins: imports them first, where it runs.

    A Dask worker unpickles this builder and, before its first run, imports the
    experiment's ``[plugins] modules``, so that the parts they register are
    there; the modules must be importable on every worker.

    Parameters
    ----------
    plugins : tuple of str
        The modules to import.
    resolved : bool
        The specs were resolved by this package version (see :func:`compute_chunk`).
    """

    plugins: tuple[str, ...]
    resolved: bool = False

    def __call__(self, spec: Mapping[str, Any]) -> Any:
        try:
            load_plugins(self.plugins, "plugins.modules")
        except ParameterError as exc:  # the machine's: the module is not importable here
            raise v.MachineError(f"{exc} (on {os.uname().nodename})") from exc
        return build_run(spec, resolved=self.resolved)
