"""Many runs at once: :func:`simulate_batch`, and the machinery :func:`simulate` shares.

Runs are grouped by what must be equal in one compiled call (the parts'
kernel functions, the number of joints, the step, the number of steps and
the shapes of the parts' parameters); each group runs in one call of a
generated loop (:mod:`tacitarm.simulation._codegen`), in parallel over
numba threads. Runs whose controller or engine has no kernel run one after
the other on the plain-Python loop.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tacitarm import _validation as v
from tacitarm.metrics.cycles import (
    ENERGY_READINGS,
    accumulators,
    cycle_metrics,
    metrics_from_accumulators,
    reading_energies,
    segment_rows,
)
from tacitarm.metrics.health import assess
from tacitarm.result import SimulationResult
from tacitarm.simulation import _loopparts
from tacitarm.simulation._loop import (
    execute,
)
from tacitarm.simulation.run import (
    INTEGRATORS,
    MAX_STEPS,
    MEMORY_SHARE,
    Run,
    _Prepared,
    check_memory,
    parse_record,
    physical_memory,
    prepare,
    record_bytes,
    run_engine_options,
)
from tacitarm.simulation.stability import check_batch_stability

__all__ = [
    "INTEGRATORS",
    "MAX_STEPS",
    "MEMORY_SHARE",
    "BatchResult",
    "Run",
    "check_memory",
    "collect",
    "execute",
    "parse_record",
    "physical_memory",
    "prepare",
    "record_bytes",
    "simulate_batch",
]


def concat_columns(parts: Sequence[Mapping[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Stack column dicts row-wise; a column missing from a part is NaN (float) there.

    The columns come in the order they are first seen.
    """
    names: dict[str, None] = {}
    for part in parts:
        names.update(dict.fromkeys(part))
    out: dict[str, np.ndarray] = {}
    for name in names:
        pieces = []
        for part in parts:
            if name in part:
                pieces.append(np.asarray(part[name]))
            else:
                rows = len(next(iter(part.values()))) if part else 0
                pieces.append(np.full(rows, np.nan))
        out[name] = np.concatenate(pieces) if pieces else np.empty(0)
    return out


def merge_cycle_columns(parts: Sequence[Mapping[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Cycle columns of several parts (each sorted), stacked and sorted by run, then cycle."""
    if not parts:
        return {}
    if len(parts) == 1:
        return dict(parts[0])
    out = concat_columns(parts)
    order = np.lexsort((out["cycle"], out["run"]))
    return {k: col[order] for k, col in out.items()}


@dataclass(frozen=True)
class BatchResult:
    """What :func:`simulate_batch` returns.

    Attributes
    ----------
    runs : tuple of Run
        The runs, in the order given.
    record : str
        The record mode.
    status : tuple of dict
        Per run: ``status`` (``"ok"`` or ``"diverged"``), ``t_stop_s`` (the time
        the run stopped [s]), ``joint`` (the offending joint or ``None``),
        ``reason``, ``path`` (``"compiled"`` or ``"python"``) and ``path_reason``.
    results : tuple of SimulationResult or None
        The time series of each run (``record="full"`` or ``"every:K"``);
        ``None`` with ``record="cycles"``.
    learned_state : tuple of dict
        The controller's learned state after each run.
    final_q, final_qd : ndarray, shape (R, n)
        Final states [rad], [rad/s] (runs with different n: a tuple of arrays).
    """

    runs: tuple[Run, ...]
    record: str
    status: tuple[dict[str, Any], ...]
    results: tuple[Any, ...] | None
    learned_state: tuple[dict[str, np.ndarray], ...]
    final_q: tuple[np.ndarray, ...]
    final_qd: tuple[np.ndarray, ...]
    _segments: tuple[Any, ...] = ()

    def __len__(self) -> int:
        return len(self.runs)

    def segment_metrics(self, i: int, energy: str = "abs_work"):
        """The :class:`~tacitarm.metrics.CycleMetrics` of run ``i`` (per cycle or trial)."""
        if self.results is not None:
            return cycle_metrics(self.results[i], energy=energy)
        acc, t_end, dt = self._segments[i]
        return metrics_from_accumulators(acc, t_end, dt, energy)

    def cycles(self):
        """Per-segment metrics as a pandas DataFrame, one row per run and cycle (or trial).

        The columns of :meth:`cycle_columns`, in its order.
        """
        import pandas as pd

        cols = self.cycle_columns()
        return pd.DataFrame(cols) if cols else pd.DataFrame()

    def cycle_columns(self) -> dict[str, np.ndarray]:
        """Per-segment metrics as columns (numpy arrays), one row per run and cycle (or trial).

        Rows sorted by run, then cycle; empty (``{}``) when no run completed a cycle.

        Columns: ``run``, ``cycle`` (1-based), ``t_end_s``, ``error_rms_m``,
        ``energy_j``, ``energy_ff_j``, ``energy_fb_j`` (the ``abs_work``
        reading), ``share_ff``, ``share_fb``, ``energy_<joint>_j`` per joint,
        ``correlation``, the cycle-to-cycle variabilities ``var_error_rms_m``,
        ``var_energy_j``, ``var_energy_ff_j``, ``var_energy_fb_j``, and for every
        named reading ``R`` of :data:`tacitarm.metrics.ENERGY_READINGS` the
        columns ``R``, ``R_ff`` and ``R_fb`` (J, or N^2 m^2 s for
        ``torque_squared``). Runs with other joints than the first group's
        have NaN in the joint columns they lack.
        """
        # one vectorised pass per group of runs with the same joints and step
        groups: dict[tuple, list[int]] = {}
        for i, run in enumerate(self.runs):
            groups.setdefault((run.arm.joint_names, float(run.dt)), []).append(i)
        frames = []
        for (names, _), members in groups.items():
            parts, t_end, run_idx, cycle_idx = [], [], [], []
            for i in members:
                if self.results is not None:
                    res = self.results[i]
                    acc = accumulators(res)
                    te = segment_rows(res)[:, 1] * res.sample_dt
                    dt = res.sample_dt
                else:
                    acc, te, dt = self._segments[i]
                parts.append(acc)
                t_end.append(te)
                run_idx.append(np.full(acc.shape[0], i, dtype=np.int64))
                cycle_idx.append(np.arange(1, acc.shape[0] + 1, dtype=np.int64))
            acc = np.concatenate(parts) if parts else np.empty((0, 0))
            if acc.shape[0] == 0:
                continue
            t_end_all = np.concatenate(t_end)
            cycle = np.concatenate(cycle_idx)
            first = cycle == 1
            base = metrics_from_accumulators(acc, t_end_all, dt)

            def var(x: np.ndarray, first: np.ndarray = first) -> np.ndarray:
                out = np.empty_like(x)
                out[0] = np.nan
                out[1:] = np.abs(np.diff(x))
                out[first] = np.nan
                return out

            cols: dict[str, Any] = {
                "run": np.concatenate(run_idx),
                "cycle": cycle,
                "t_end_s": t_end_all,
                "error_rms_m": base.error_rms,
                "energy_j": base.energy,
                "energy_ff_j": base.energy_ff,
                "energy_fb_j": base.energy_fb,
                "share_ff": base.share_ff,
                "share_fb": base.share_fb,
            }
            for j, name in enumerate(names):
                cols[f"energy_{name}_j"] = base.energy_joint[:, j]
            cols["correlation"] = base.correlation
            cols["var_error_rms_m"] = var(base.error_rms)
            cols["var_energy_j"] = var(base.energy)
            cols["var_energy_ff_j"] = var(base.energy_ff)
            cols["var_energy_fb_j"] = var(base.energy_fb)
            for reading in ENERGY_READINGS:
                if reading == "abs_work":
                    e, e_ff, e_fb = base.energy, base.energy_ff, base.energy_fb
                else:
                    e, e_ff, e_fb = reading_energies(acc, dt, reading)
                cols[reading] = e
                cols[f"{reading}_ff"] = e_ff
                cols[f"{reading}_fb"] = e_fb
            frames.append(cols)
        return merge_cycle_columns(frames)

    def runs_table(self):
        """Per-run status as a pandas DataFrame (one row per run)."""
        import pandas as pd

        return pd.DataFrame([{"run": i, **s} for i, s in enumerate(self.status)])


def _status_dict(p: _Prepared) -> dict[str, Any]:
    code, done, joint = p.status
    dt = p.run.dt
    if code == _loopparts.OK:
        return {
            "status": "ok",
            "t_stop_s": done * dt,
            "joint": None,
            "reason": "",
            "path": p.path,
            "path_reason": p.path_reason,
        }
    reason = (
        "the state became non-finite"
        if code == _loopparts.NONFINITE
        else f"its speed exceeded max_speed = {p.run.max_speed:g} rad/s"
    )
    return {
        "status": "diverged",
        "t_stop_s": done * dt,
        "joint": p.run.arm.joint_names[joint],
        "reason": reason,
        "path": p.path,
        "path_reason": p.path_reason,
    }


def _times(rows: int, step: float) -> np.ndarray:
    """``j * step`` [s] for ``j < rows``, in one array."""
    t = np.arange(rows, dtype=float)
    t *= step
    return t


def make_result(p, stride: int = 1) -> SimulationResult:
    """The :class:`SimulationResult` of one prepared and executed run."""
    run = p.run
    s = p.series
    rows = s["q"].shape[0]
    settings = {
        "duration": float(run.duration),
        "dt": float(run.dt),
        "integrator": run.integrator,
        "engine": run.engine,
        "max_speed": float(run.max_speed),
        "compiled": None,
        "path": p.path,
        "path_reason": p.path_reason,
        "record_stride": int(stride),
        "delay": run.delay,
        "motor_noise": run.motor_noise,
        "seed": int(run.seed),
    }
    options = run_engine_options(run)
    if options is not None:  # only when given: a result without them reads as before
        settings["engine_options"] = options
    return SimulationResult(
        t=_times(rows, run.dt * stride),
        **s,
        final_q=np.asarray(p.q, dtype=float),
        final_qd=np.asarray(p.qd, dtype=float),
        arm=run.arm,
        task=run.task,
        controller=run.controller.describe(),
        settings=settings,
        meta=dict(run.meta or {}),
        learned_state=dict(p.state or {}),
        field=None if run.field is None else run.field.to_dict(),
        q0=p.q0,
    )


def simulate_batch(
    runs: Sequence[Run],
    record: str = "cycles",
    threads: int | None = None,
    *,
    reset: bool = True,
    compiled: bool | None = None,
) -> BatchResult:
    """Run many simulations at once, in parallel over numba threads.

    Parameters
    ----------
    runs : sequence of Run or RunSpec
        The runs (a :class:`tacitarm.RunSpec` is built into its :class:`Run`).
        Every run is validated before any work; a bad one raises a
        :class:`~tacitarm.ParameterError` naming its index and field.
    record : str
        ``"full"`` (every step's time series), ``"every:K"`` (every K-th step),
        or ``"cycles"`` (default: the per-cycle or per-trial metrics, accumulated
        inside the loop, and no time series).
    threads : int, optional
        numba threads to use (default: numba's setting, all cores).
    reset : bool
        Reset each controller before its run (default). With ``False`` a run
        continues from the controller's learned state.
    compiled : bool, optional
        As for :func:`tacitarm.simulate`.

    Returns
    -------
    BatchResult
        A run that diverges stops and reports its own status; the others go on.
    """
    if isinstance(runs, Run) or hasattr(runs, "to_run") or not isinstance(runs, Sequence):
        raise v.ParameterError(f"runs must be a sequence of Run, got {type(runs).__name__}")
    runs = [r.to_run() if hasattr(r, "to_run") and not isinstance(r, Run) else r for r in runs]
    mode, stride = parse_record(record)
    seen: dict[int, int] = {}
    for i, r in enumerate(runs):
        if isinstance(r, Run):
            prev = seen.setdefault(id(r.controller), i)
            if prev != i:
                raise v.ParameterError(
                    f"runs[{i}].controller is the same object as runs[{prev}].controller; "
                    "give each run its own controller (their learned states would mix)"
                )
    prepared = [prepare(i, r, compiled=compiled, reset=reset) for i, r in enumerate(runs)]
    check_memory(prepared, mode, stride)
    check_batch_stability(prepared)
    execute(prepared, record, threads)
    return collect(prepared, runs, record)


def collect(prepared: Sequence[_Prepared], runs: Sequence[Run], record: str) -> BatchResult:
    """The :class:`BatchResult` of executed runs (shared by :class:`tacitarm.Session`)."""
    mode, stride = parse_record(record)
    results = None
    segments: list[Any] = []
    if mode != "cycles":
        results = tuple(assess(make_result(p, stride)) for p in prepared)
    else:
        for p in prepared:
            bounds = p.run.task.segment_bounds(p.n_steps, p.run.dt)
            done = p.status[1]
            keep = int(np.sum(bounds[:, 1] <= done))
            segments.append((p.acc[:keep], bounds[:keep, 1] * p.run.dt, p.run.dt))
    return BatchResult(
        runs=tuple(runs),
        record=record,
        status=tuple(_status_dict(p) for p in prepared),
        results=results,
        learned_state=tuple(p.state or {} for p in prepared),
        final_q=tuple(p.q for p in prepared),
        final_qd=tuple(p.qd for p in prepared),
        _segments=tuple(segments),
    )
