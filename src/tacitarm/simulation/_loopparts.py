"""Building blocks the generated loops share: divergence check, records, in-loop metrics.

All are compiled with ``inline="always"`` into the generated entry points of
:mod:`tacitarm.simulation._codegen`; none allocates.

Stack arrays
------------
:func:`stack_array` gives the loop its small working arrays (the state, sines
and cosines, the Jacobian, the torques, the engine's scratch) on the stack of
the compiled function rather than on the heap. The compiler then knows that
they overlap nothing else, keeps their elements in registers across the
inlined kernels, and drops the stores and reloads between one kernel and the
next: about a fifth of a step on this machine (back to back, one run of 70 s).

In-loop metrics
---------------
``acc[k]`` accumulates segment ``k`` (a reaching cycle or a trial) in
:data:`tacitarm.result.N_HEAD` + 9 n slots:

``0`` steps, ``1`` sum of squared endpoint error [m^2], ``2, 3`` the first
shoulder and elbow angle of the segment [rad] (the shift of the sums below),
``4..8`` shifted sums ``a, b, a^2, b^2, a b`` of those two angles, then for
each torque ``k`` (applied, feedback, feedforward) and joint ``i`` at
``N_HEAD + 3 (k n + i)``: the sums of ``|tau qd|`` [W], ``tau qd`` [W] and
``tau^2`` [N^2 m^2]. :func:`tacitarm.metrics.cycles.metrics_from_accumulators`
turns them into the per-segment metrics.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

OK = 0
NONFINITE = 1
TOO_FAST = 2


@intrinsic
def stack_array(typingctx, rows, cols):  # pragma: no cover - compiled
    """A C-contiguous float64 array on the stack of the calling compiled function.

    ``stack_array(r, 0)`` has shape ``(r,)``, ``stack_array(r, c)`` shape
    ``(r, c)``; both sizes must be integer literals (the generated loop writes
    them out). Its elements are uninitialised. It lives as long as the function
    that made it (here: the whole loop) and has no reference count, so it must
    not outlive that function: the loop passes it only to the kernels it calls.
    """
    if not (isinstance(rows, types.IntegerLiteral) and isinstance(cols, types.IntegerLiteral)):
        return None
    r, c = int(rows.literal_value), int(cols.literal_value)
    if r < 1 or c < 0:
        return None
    dims = (r,) if c == 0 else (r, c)
    arrty = types.Array(types.float64, len(dims), "C")
    steps = (8,) if c == 0 else (8 * c, 8)

    def codegen(context, builder, signature, args):
        intp = context.get_value_type(types.intp)
        data = cgutils.alloca_once(
            builder, context.get_data_type(types.float64), size=r * max(c, 1)
        )
        arr = context.make_array(arrty)(context, builder)
        context.populate_array(
            arr,
            data=data,
            shape=cgutils.pack_array(builder, [intp(d) for d in dims], ty=intp),
            strides=cgutils.pack_array(builder, [intp(x) for x in steps], ty=intp),
            itemsize=intp(8),
            meminfo=None,
        )
        return arr._getvalue()

    return arrty(rows, cols), codegen


@njit(nogil=True, error_model="numpy", inline="always")
def state_ok(n, j, q, qd, max_speed, status):  # pragma: no cover - compiled
    """Check the state after step ``j``; on divergence fill ``status`` and return False.

    ``status`` receives ``(code, steps completed, joint)``: code 1 when a state
    became non-finite (the first such joint), 2 when a joint speed exceeded
    ``max_speed`` [rad/s] (the fastest joint).
    """
    fastest = 0
    for i in range(n):
        if not (math.isfinite(q[i]) and math.isfinite(qd[i])):
            status[0] = NONFINITE
            status[1] = j + 1
            status[2] = i
            return False
        if abs(qd[i]) > abs(qd[fastest]):
            fastest = i
    if abs(qd[fastest]) > max_speed:
        status[0] = TOO_FAST
        status[1] = j + 1
        status[2] = fastest
        return False
    return True


@njit(nogil=True, error_model="numpy", inline="always")
def record_row(n, row, q, qd, fb, ff, p, r, rec_joint, rec_task):  # pragma: no cover
    """Write one row of the time series."""
    for i in range(n):
        rec_joint[0, row, i] = q[i]
        rec_joint[1, row, i] = qd[i]
        rec_joint[2, row, i] = fb[i]
        rec_joint[3, row, i] = ff[i]
    rec_task[0, row, 0] = p[0]
    rec_task[0, row, 1] = p[1]
    rec_task[1, row, 0] = r[0]
    rec_task[1, row, 1] = r[1]


# --- motor noise: a counter-based generator, the same bits on every path -------------------

_GOLDEN = 0x9E3779B97F4A7C15
_MIX1 = 0xBF58476D1CE4E5B9
_MIX2 = 0x94D049BB133111EB


@njit(nogil=True, error_model="numpy", inline="always")
def _splitmix(x):  # pragma: no cover - compiled
    """SplitMix64 output for the 64-bit counter ``x``."""
    z = x
    z = (z ^ (z >> np.uint64(30))) * np.uint64(_MIX1)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(_MIX2)
    return z ^ (z >> np.uint64(31))


@njit(nogil=True, error_model="numpy", inline="always")
def next_normal(counter):  # pragma: no cover - compiled
    """One standard normal draw; ``counter`` (uint64[1]) advances by two.

    SplitMix64 (Steele, Lea and Flood 2014) gives two uniforms from the
    counter, Box-Muller turns them into a normal. Each run's counter starts
    from its seed, so the draws depend only on the seed and the step, never on
    the thread or the batch.
    """
    c = counter[0] + np.uint64(_GOLDEN)
    a = _splitmix(c)
    c = c + np.uint64(_GOLDEN)
    b = _splitmix(c)
    counter[0] = c
    u1 = (float(a >> np.uint64(11)) + 1.0) * (1.0 / 9007199254740992.0)  # (0, 1]
    u2 = float(b >> np.uint64(11)) * (1.0 / 9007199254740992.0)  # [0, 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


def seed_counter(seed: int) -> np.ndarray:
    """The generator state for ``seed``: a uint64 counter, itself mixed from the seed."""
    return np.array([(int(seed) * _GOLDEN + 0x632BE59BD9B4E019) % 2**64], dtype=np.uint64)
