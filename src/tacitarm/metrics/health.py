"""A run's health: what looks wrong with it, and the one tolerance of *settled*.

:func:`assess` fills :attr:`tacitarm.result.SimulationResult.health`; the
simulation calls it on every result. :data:`CONVERGED_TOLERANCE` is the one
tolerance of "settled" that the health codes (at twice it,
:data:`SETTLE_TOLERANCE`), the sweeps' run classes and the sensitivity study
share. Their windows differ: the sweeps' ``converged`` class looks at the last
:data:`tacitarm.sweeps.classify.WINDOW` cycles, the sensitivity study at the
last cycle, and ``unsettled`` here at the last three, warning only where the
changes do not shrink.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from tacitarm import _validation as v
from tacitarm._jit import cached_njit
from tacitarm.metrics.cycles import segment_rows
from tacitarm.result import SimulationResult

__all__ = ["CONVERGED_TOLERANCE", "SETTLE_TOLERANCE", "assess"]

#: Largest relative cycle-to-cycle change of the RMS error and of the energy of a
#: run that has *converged* (settled) [-]: the sweeps' ``converged`` class and the
#: sensitivity study's settled runs both use it.
CONVERGED_TOLERANCE = 0.01
#: Relative change of the last cycle's error or energy over the one before it above
#: which :func:`assess` flags a run ``unsettled`` [-]: twice the converged tolerance,
#: so that a run still converging slowly (the sweeps' ``slow`` class) is not warned
#: about, only one whose changes do not shrink.
SETTLE_TOLERANCE = 2 * CONVERGED_TOLERANCE


@cached_njit(nogil=True)
def _travel(q, q0, every):  # pragma: no cover - compiled
    """Largest excursion [rad] of each joint from ``q0``: rows ``0, every, ...`` and the last."""
    rows, n = q.shape
    out = np.zeros(n)
    if rows == 0:
        return out
    for j in range(0, rows + every, every):
        r = min(j, rows - 1)
        for i in range(n):
            d = abs(q[r, i] - q0[i])
            if d > out[i]:
                out[i] = d
    return out


@cached_njit(nogil=True)
def _segment_sums(endpoint, target, tau_fb, tau_ff, qd, lo, hi):  # pragma: no cover - compiled
    """Rows ``[lo, hi)``: sum and largest of the squared endpoint error [m^2], and
    ``sum |(tau_fb + tau_ff) qd|`` [W] (the energy per step over ``dt``)."""
    sq = 0.0
    far = 0.0
    work = 0.0
    n = qd.shape[1]
    for r in range(lo, hi):
        ex = endpoint[r, 0] - target[r, 0]
        ey = endpoint[r, 1] - target[r, 1]
        e2 = ex * ex + ey * ey
        sq += e2
        if e2 > far:
            far = e2
        for i in range(n):
            work += abs((tau_fb[r, i] + tau_ff[r, i]) * qd[r, i])
    return sq, far, work


def assess(result: SimulationResult) -> SimulationResult:
    """Return ``result`` with :attr:`~SimulationResult.health` filled in.

    The rules, each a code with a sentence:

    ``strayed``
        In the last complete segment (cycle or trial) the endpoint was farther
        from the target than the task's own extent (the line's length, the
        circle's diameter): it is not following the task.
    ``spinning``
        A joint turned more than a full turn (2 pi rad) away from its start
        (looked at every 8th recorded row and the last).
    ``unsettled``
        For a periodic task with at least three whole cycles: the last cycle's
        RMS error grew by more than :data:`SETTLE_TOLERANCE` (relative) over the
        cycle before, or its energy changed by more than that and by no less
        than in the cycle before (the changes do not shrink). A run still
        learning or still in its start-up transient, whose changes shrink, is
        not flagged.
    """
    health: dict[str, str] = {}
    names = result.arm.joint_names
    if result.q.shape[0] > 0:
        # every 8th row and the last (a health check, not a measurement: a joint moves
        # far less than a turn in 8 steps, and this keeps the check cheap)
        travel = _travel(result.q, np.asarray(result.q0, dtype=float), 8)
        worst = int(np.argmax(travel))
        if travel[worst] > 2.0 * math.pi:
            health["spinning"] = (
                f"joint {worst} ({names[worst]}) turned {travel[worst] / (2 * math.pi):.1f} full "
                "turns away from its start: the run is not a reaching movement"
            )
    try:
        bounds = segment_rows(result)
    except v.ParameterError:
        bounds = np.empty((0, 2), dtype=np.int64)
    sums = {}
    for lo, hi in bounds[-3:] if bounds.shape[0] else ():
        sums[(int(lo), int(hi))] = _segment_sums(
            result.endpoint, result.target, result.tau_fb, result.tau_ff, result.qd, lo, hi
        )
    if bounds.shape[0] >= 1:
        a, b = bounds[-1]
        far = math.sqrt(sums[(int(a), int(b))][1])
        extent = result.task.extent()
        if far > extent:
            health["strayed"] = (
                f"in the last {result.task.segment_kind} the endpoint strayed {far:.3g} m "
                f"from the target, more than the task's extent of {extent:.3g} m"
            )
    if result.task.segment_kind == "cycle" and bounds.shape[0] >= 3:
        last = []
        for lo, hi in bounds[-3:]:
            sq, _, work = sums[(int(lo), int(hi))]
            last.append((math.sqrt(sq / max(int(hi - lo), 1)), work))
        (_, w0), (e1, w1), (e2, w2) = last
        problems = []
        d_err = (e2 - e1) / e1 if e1 > 0 else 0.0
        d_prev = (w1 - w0) / w0 if w0 > 0 else 0.0
        d_energy = (w2 - w1) / w1 if w1 > 0 else 0.0
        if d_err > SETTLE_TOLERANCE:
            problems.append(f"the RMS error grew by {100 * d_err:.1f} % in the last cycle")
        if abs(d_energy) > SETTLE_TOLERANCE and abs(d_energy) >= abs(d_prev):
            problems.append(
                f"the energy changed by {100 * d_energy:+.1f} % in the last cycle, no less than "
                f"the {100 * d_prev:+.1f} % of the cycle before"
            )
        if problems:
            health["unsettled"] = (
                "the cycles are not settling: "
                + "; ".join(problems)
                + f" (tolerance {100 * SETTLE_TOLERANCE:g} %)"
            )
    return dataclasses.replace(result, health=health)
