"""Classify a run from its per-cycle metrics: converged, slow, unsettled, diverged, out of reach.

:func:`classify_run` looks at one run's cycle table (the columns of
:meth:`tacitarm.BatchResult.cycles`: ``cycle``, ``error_rms_m`` and
``energy_j`` at least), its status (``BatchResult.status[i]``) and, when
given, a *twin*: the same run started 1e-9 rad away. The rules, applied in
this order (the first that matches wins):

``diverged``
    The engine stopped the run: ``status["status"] == "diverged"`` (a
    non-finite state or a joint faster than ``max_speed``), or no whole
    cycle was completed, or a cycle's error or energy is not finite.
``out_of_reach``
    The target or the endpoint leaves the workspace: the target's largest
    distance from the shoulder ``target_max_m`` exceeds the arm's reach
    ``reach_m`` (when both are given), or the last cycle's RMS error exceeds
    the task's extent ``extent_m`` (the line's length; the paper's line,
    :data:`DEFAULT_EXTENT_M`, when not given): an endpoint that far from
    the target on average is not tracking it (the arm has fallen or spins).
``unsettled`` (chaotic)
    With a ``twin``: over the last :data:`WINDOW` cycles the two runs' RMS
    errors or energies differ by more than :data:`PART_TOL` (relative).
    A run on a stable periodic orbit forgets a 1e-9 rad difference; one
    that amplifies it to 1e-3 is sensitive to rounding.
``converged``
    The largest cycle-to-cycle change of the RMS error and of the energy
    over the last :data:`WINDOW` cycles, relative to the cycle's value, is
    below :data:`CONVERGED_TOL` for both.
``slow``
    Not converged, but still improving: the RMS error fell in every one of
    the last :data:`WINDOW` cycles (fewer on a short run, at least
    :data:`MIN_CYCLES` in all).
``unsettled``
    Everything else: the cycles change by more than the tolerance and the
    error does not fall steadily (oscillating, wandering, chaotic).

A run with fewer than :data:`MIN_CYCLES` whole cycles is ``unsettled``
("too short to judge") unless an earlier rule applies.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from tacitarm import _validation as v
from tacitarm.metrics.health import CONVERGED_TOLERANCE
from tacitarm.paper import paper_task

__all__ = [
    "CLASSES",
    "CONVERGED_TOL",
    "DEFAULT_EXTENT_M",
    "MIN_CYCLES",
    "PART_TOL",
    "WINDOW",
    "classify_arrays",
    "classify_run",
    "run_class_inputs",
]

#: The classes, in the order of the rules.
CLASSES = ("diverged", "out_of_reach", "converged", "slow", "unsettled")
#: Number of last cycles the rules look at.
WINDOW = 5
#: Largest relative cycle-to-cycle change of error and energy of a converged run [-]
#: (:data:`tacitarm.metrics.health.CONVERGED_TOLERANCE`, the one definition).
CONVERGED_TOL = CONVERGED_TOLERANCE
#: Relative difference of error or energy at which a run and its twin have parted [-].
PART_TOL = 1e-3
#: Fewest whole cycles needed to judge convergence or a trend.
MIN_CYCLES = 3
#: Extent of the paper's line (eq. 3), ``|p1 - p2|`` [m]: the default lost-tracking error.
DEFAULT_EXTENT_M = paper_task().extent()


def _column(cycles: Any, name: str) -> np.ndarray:
    try:
        col = cycles[name]
    except (KeyError, TypeError, IndexError):
        have = list(getattr(cycles, "columns", []))
        raise v.ParameterError(
            f"cycles must have a column {name!r} (as BatchResult.cycles() gives); got columns "
            f"{have}"
        ) from None
    return np.asarray(col, dtype=float)


def _ordered(cycles: Any) -> tuple[np.ndarray, np.ndarray]:
    err = _column(cycles, "error_rms_m")
    energy = _column(cycles, "energy_j")
    if "cycle" in getattr(cycles, "columns", ()):
        order = np.argsort(np.asarray(cycles["cycle"]), kind="stable")
        err, energy = err[order], energy[order]
    return err, energy


def _worst_rel_change(x: list[float]) -> float:
    """Largest relative change ``|x[i+1] - x[i]| / max(|x[i+1]|, 1e-300)`` [-].

    ``x`` holds at least two finite values.
    """
    return max(abs(b - a) / max(abs(b), 1e-300) for a, b in itertools.pairwise(x))


def classify_run(
    cycles: Any,
    status: Mapping[str, Any],
    *,
    twin: Any | None = None,
    reach_m: float | None = None,
    target_max_m: float | None = None,
    extent_m: float | None = None,
) -> tuple[str, str]:
    """The class of one run and a one-line reason (rules in the module docstring).

    Parameters
    ----------
    cycles : pandas.DataFrame
        One run's rows of :meth:`tacitarm.BatchResult.cycles` (columns
        ``error_rms_m`` [m] and ``energy_j`` [J]; sorted by ``cycle`` if present).
    status : mapping
        The run's status, ``BatchResult.status[i]``: ``status`` is ``"ok"``
        or ``"diverged"``; ``t_stop_s`` [s] and ``reason`` are quoted.
    twin : pandas.DataFrame, optional
        The cycle rows of the same run started 1e-9 rad away (chaos test).
    reach_m : float, optional
        The arm's reach, ``ArmParams.reach`` [m].
    target_max_m : float, optional
        The target's largest distance from the shoulder, ``Task.max_distance()`` [m].
    extent_m : float, optional
        The task's extent, ``Task.extent()`` [m] (default :data:`DEFAULT_EXTENT_M`).

    Returns
    -------
    tuple of str
        ``(class, reason)``; the class is one of :data:`CLASSES`.
    """
    if not isinstance(status, Mapping) or status.get("status", "ok") != "ok":
        # diverged (the cycles are not looked at), or a status classify_arrays refuses
        return classify_arrays(np.empty(0), np.empty(0), status)
    err, energy = _ordered(cycles)
    return classify_arrays(
        err,
        energy,
        status,
        twin=None if twin is None else _ordered(twin),
        reach_m=reach_m,
        target_max_m=target_max_m,
        extent_m=extent_m,
    )


def classify_arrays(
    err: np.ndarray,
    energy: np.ndarray,
    status: Mapping[str, Any],
    *,
    twin: tuple[np.ndarray, np.ndarray] | None = None,
    reach_m: float | None = None,
    target_max_m: float | None = None,
    extent_m: float | None = None,
) -> tuple[str, str]:
    """:func:`classify_run` on one run's per-cycle arrays, in cycle order.

    Parameters
    ----------
    err : ndarray, shape (K,)
        RMS error of each cycle [m].
    energy : ndarray, shape (K,)
        Energy of each cycle [J].
    status : mapping
        As in :func:`classify_run`.
    twin : tuple of ndarray, optional
        ``(err, energy)`` of the twin run, in cycle order.
    reach_m, target_max_m, extent_m : float, optional
        As in :func:`classify_run` [m].

    Returns
    -------
    tuple of str
        ``(class, reason)``.
    """
    if not isinstance(status, Mapping):
        raise v.ParameterError(f"status must be a mapping (BatchResult.status[i]), got {status!r}")
    state = status.get("status", "ok")
    if state not in ("ok", "diverged"):
        raise v.ParameterError(f"status['status'] must be 'ok' or 'diverged', got {state!r}")
    if state == "diverged":
        t = status.get("t_stop_s")
        when = f" at t = {float(t):.4g} s" if t is not None else ""
        why = status.get("reason") or "the engine stopped it"
        return "diverged", f"the run diverged{when}: {why}"
    extent = DEFAULT_EXTENT_M if extent_m is None else v.real("extent_m", extent_m, positive=True)
    if reach_m is not None and target_max_m is not None:
        reach = v.real("reach_m", reach_m, positive=True)
        far = v.real("target_max_m", target_max_m, nonnegative=True)
        if far > reach:
            return (
                "out_of_reach",
                f"the target goes {far:.4g} m from the shoulder, beyond the arm's reach of "
                f"{reach:.4g} m",
            )
    err = np.asarray(err, dtype=float)
    energy = np.asarray(energy, dtype=float)
    K = err.shape[0]
    if K == 0:
        return "diverged", "no whole cycle was completed"
    if not (np.isfinite(err).all() and np.isfinite(energy).all()):
        bad = int(np.flatnonzero(~(np.isfinite(err) & np.isfinite(energy)))[0]) + 1
        return "diverged", f"cycle {bad}'s error or energy is not finite"
    if err[-1] > extent:
        return (
            "out_of_reach",
            f"the last cycle's RMS error {err[-1]:.3g} m exceeds the task's extent of "
            f"{extent:.3g} m: the endpoint is not tracking the target",
        )
    if twin is not None:
        terr, tenergy = (np.asarray(x, dtype=float) for x in twin)
        m = min(K, terr.shape[0])
        if m == 0 or terr.shape[0] != K:
            return (
                "unsettled",
                f"the twin run (start 1e-9 rad away) completed {terr.shape[0]} cycles, "
                f"this one {K}: they parted",
            )
        lo = max(0, m - WINDOW)
        with np.errstate(invalid="ignore", divide="ignore"):
            de = np.abs(terr[lo:m] - err[lo:m]) / np.maximum(err[lo:m], 1e-300)
            dw = np.abs(tenergy[lo:m] - energy[lo:m]) / np.maximum(energy[lo:m], 1e-300)
        part = float(np.nanmax(np.concatenate([de, dw]))) if m - lo else 0.0
        if not math.isfinite(part) or part > PART_TOL:
            return (
                "unsettled",
                f"chaotic: the twin run (start 1e-9 rad away) differs by {part:.2g} (relative) "
                f"in the last {m - lo} cycles, more than {PART_TOL:g}",
            )
    if K < MIN_CYCLES:
        return "unsettled", f"only {K} whole cycle(s), fewer than {MIN_CYCLES}: too short to judge"
    w = min(WINDOW, K - 1)
    # the last w + 1 cycles as Python floats: the same IEEE operations as numpy's
    # (a test ties them), without numpy's cost per call on a handful of values
    tail_e = err[-(w + 1) :].tolist()
    worst_e = _worst_rel_change(tail_e)
    worst_w = _worst_rel_change(energy[-(w + 1) :].tolist())
    if worst_e < CONVERGED_TOL and worst_w < CONVERGED_TOL:
        return (
            "converged",
            f"over the last {w} cycles the error changed by at most {100 * worst_e:.2g} % and "
            f"the energy by {100 * worst_w:.2g} % per cycle (< {100 * CONVERGED_TOL:g} %)",
        )
    if all(b - a < 0.0 for a, b in itertools.pairwise(tail_e)):
        return (
            "slow",
            f"still improving: the error fell in each of the last {w} cycles, to "
            f"{err[-1]:.3g} m, by up to {100 * worst_e:.2g} % per cycle "
            f"(>= {100 * CONVERGED_TOL:g} %)",
        )
    return (
        "unsettled",
        f"not settling: over the last {w} cycles the error changed by up to "
        f"{100 * worst_e:.2g} % and the energy by {100 * worst_w:.2g} % per cycle, "
        "without a steady fall of the error",
    )


def run_class_inputs(run: Any) -> dict[str, float]:
    """The optional geometry arguments of :func:`classify_run` for a :class:`tacitarm.Run`.

    Returns ``{"reach_m": arm.reach, "target_max_m": task.max_distance(), "extent_m":
    task.extent()}`` [m], leaving out what the task does not define.
    """
    out: dict[str, float] = {"reach_m": float(run.arm.reach)}
    for key, name in (("target_max_m", "max_distance"), ("extent_m", "extent")):
        fn = getattr(run.task, name, None)
        if callable(fn):
            out[key] = float(fn())
    return out
