"""The vector environment's work around its compiled session call, compiled too.

Two passes over the lanes a step: :func:`clip_actions` before the session's
call (the checks and the clip of the actions) and :func:`interval` after it
(rewards, the info's arrays, the ends of the episodes). In numpy they took
about ten calls each, and several of numpy's kernels (its reductions such as
``ndarray.all()``, ``np.maximum``) run AVX-512 code, after which a Xeon with
AVX-512 (the project's 2-core machine) ran the next millisecond or more of
scalar code about a quarter slower: the session's own compiled loop of 1024
lanes took 1.25 ms after one ``all()`` of 3072 flags against 1.0 ms alone,
and a plain scalar loop the same. These loops are compiled by numba, whose
code keeps to 256-bit vectors (no slowdown measured after them).

They compute exactly what :meth:`tacitarm.envs.ReachCore.step_one` computes
for one lane on Python floats, in the same order (IEEE double arithmetic,
no fused operations): a lane of the vector environment has the bits of a
single environment (a test).
"""

from __future__ import annotations

import math

from tacitarm._jit import cached_njit

__all__ = ["clip_actions", "interval"]

#: Rows of :func:`interval`'s float output, in order.
FLOAT_ROWS = (
    "reward",
    "error_rms_m",
    "error_sq_integral_m2s",
    "energy_j",
    "energy_fb_j",
    "energy_ff_j",
    "energy_agent_j",
    "t_s",
)


@cached_njit(nogil=True)
def clip_actions(actions, ignore, any_ignored, high, torque, clipped):  # pragma: no cover
    """Clip ``actions`` (N, n) to ``[-high, high]`` into ``torque``; mark clipped lanes.

    Rows where ``ignore`` is True (when ``any_ignored``) are taken as zero.
    Returns the flat index of the first element that is not finite, or -1.
    """
    lanes, n = actions.shape
    for b in range(lanes):
        hit = False
        skip = any_ignored and ignore[b]
        for i in range(n):
            x = 0.0 if skip else actions[b, i]
            if not math.isfinite(x):
                return b * n + i
            h = high[i]
            if x > h:
                x = h
                hit = True
            elif x < -h:
                x = -h
                hit = True
            torque[b, i] = x
        clipped[b] = hit
    return -1


@cached_njit(nogil=True)
def interval(
    win, status, dt, error_weight, energy_weight, max_error, last_step, was_reset, floats, flags
):  # pragma: no cover
    """One interval's numbers per lane (see the module docstring); returns whether any ended.

    ``floats`` (8, N) receives the rows :data:`FLOAT_ROWS`; ``flags`` (4, N)
    the lane's health (running), terminated, truncated, and ended (either).
    A lane in ``was_reset`` (reset at this step) gets a reward of 0 and
    neither end.
    """
    lanes = win.shape[0]
    ended_any = False
    for b in range(lanes):
        cnt = win[b, 0]
        err = win[b, 1]
        work = win[b, 2]
        steps = status[b, 1]
        err_dt = err * dt
        work_dt = work * dt
        rms = math.sqrt(err / max(cnt, 1.0))
        ok = status[b, 0] == 0
        terminated = not ok or not rms <= max_error
        truncated = not terminated and steps >= last_step
        reward = -(error_weight * err_dt + energy_weight * work_dt)
        if was_reset[b]:
            reward = 0.0
            terminated = False
            truncated = False
        floats[0, b] = reward
        floats[1, b] = rms
        floats[2, b] = err_dt
        floats[3, b] = work_dt
        floats[4, b] = win[b, 3] * dt
        floats[5, b] = win[b, 4] * dt
        floats[6, b] = win[b, 5] * dt
        floats[7, b] = steps * dt
        flags[0, b] = ok
        flags[1, b] = terminated
        flags[2, b] = truncated
        flags[3, b] = terminated or truncated
        ended_any = ended_any or terminated or truncated
    return ended_any
