"""The kernel contract: how controllers, tasks, force fields and engines join the compiled loop.

The simulation loop is not written by hand. For each combination of parts it
is generated from the parts' compiled functions (see
:mod:`tacitarm.simulation._codegen`), compiled once with numba and cached on
disk under a name that hashes every source file it depends on. A part joins
the loop by returning a :class:`Kernel` from one method:

=================  ==========================================  =========================
part               method                                      kernel function ``fn``
=================  ==========================================  =========================
controller         ``Controller.kernel()``                     ``fn(n, t, dt, q, qd, p,
                                                               jac, r, rd, rdd, params,
                                                               state, fb, ff)``
task               ``Task.kernel(dt)``                         ``fn(j, t, params, state,
                                                               r, rd, rdd) -> segment``
force field        ``ForceField.kernel()``                     ``fn(n, t, q, qd, p, jac,
                                                               params, state, tau_ext)``
engine             ``Engine.kernel()``                         ``fn(n, dt, q, qd, tau, s,
                                                               c, params, scratch)``
=================  ==========================================  =========================

Arguments of the kernel functions
---------------------------------
``n`` : int
    Number of joints (a compile-time constant in the generated loop).
``j``, ``t``, ``dt`` : int, float, float
    Step index, time ``j * dt`` [s] and step [s].
``q``, ``qd`` : float64[n]
    Joint angles [rad] and velocities [rad/s]. The controller receives
    *copies*: writing to them cannot move the plant.
``p``, ``jac`` : float64[2], float64[2, n]
    Endpoint [m] and kinematic Jacobian [m/rad] from forward kinematics.
``r``, ``rd``, ``rdd`` : float64[2]
    Target position [m], velocity [m/s] and acceleration [m/s^2]; the task
    kernel writes them, the controller reads them.
``params`` : tuple
    The part's constants for one run, in the order of :attr:`Kernel.params`.
``state`` : tuple of float64 arrays
    The part's mutable state for one run (updated in place), in the order of
    :attr:`Kernel.state`. The loop returns the final state.
``fb``, ``ff`` : float64[n]
    The controller writes its feedback and feedforward torques [N m].
``tau_ext`` : float64[n]
    The field writes the joint torques [N m] of the force it applies to the
    plant; the controller never sees them.
``tau``, ``s``, ``c`` : float64[n]
    The engine receives the torque to apply [N m] (held over the step) and
    sin/cos of the absolute segment angles of the current ``q``; it advances
    ``q`` and ``qd`` in place.
``scratch`` : float64[rows, n]
    Engine work space of :attr:`Kernel.scratch_rows` rows, allocated once per run.

The task's return value is the index of the segment (reaching cycle or
trial) that step ``j`` belongs to, or ``-1`` for a step outside every
segment; the loop accumulates per-segment metrics from it.

What a controller kernel can reach is only what it is handed: the
observation above, its own parameters and its own state. The mass matrix,
masses and inertias exist only inside the engine's kernel.

Batches
-------
The loop runs many simulations in one call. Each entry of ``params`` and
``state`` is given for one run; :func:`tacitarm.simulate_batch` stacks them
along a leading run axis, so runs grouped in one call must agree in the
parts' kernel functions and in the shapes and types of their parameters.
A parameter may be a float, an int, a bool or a float64 array.

Rounding
--------
The loop is compiled without fast-math flags: every operation rounds as
IEEE 754 says, in the order written, so a run gives the same bits alone, in
any lane of a batch and in any combination of parts. A kernel that wants a
fused multiply-add (one rounding, and one instruction on processors that have
it) writes it out with :func:`fma`; the built-in kernels do so on their hot
paths.
"""

from __future__ import annotations

from typing import Any, NamedTuple

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

__all__ = ["Kernel", "fma"]


@intrinsic
def fma(typingctx, a, b, c):  # pragma: no cover - compiled
    """``a * b + c`` rounded once (LLVM's ``llvm.fma.f64``), for compiled kernels.

    Arguments are converted to float64. Call it only from numba-compiled code.
    """
    if not all(isinstance(x, (types.Float, types.Integer)) for x in (a, b, c)):
        return None
    sig = types.float64(a, b, c)

    def codegen(context, builder, signature, args):
        vals = [
            context.cast(builder, x, ty, types.float64)
            for x, ty in zip(args, signature.args, strict=True)
        ]
        dbl = ir.DoubleType()
        fn = builder.module.declare_intrinsic(
            "llvm.fma", [dbl], ir.FunctionType(dbl, [dbl, dbl, dbl])
        )
        return builder.call(fn, vals)

    return sig, codegen


class Kernel(NamedTuple):
    """A compiled part of the simulation loop.

    Attributes
    ----------
    fn : numba dispatcher
        The part's kernel function, compiled with ``numba.njit`` (``inline="always"``
        recommended) and defined at module level, so that the generated loop can
        import it by name.
    params : tuple
        Constants of one run (floats, ints, bools or float64 arrays).
    state : tuple of ndarray
        Initial mutable state of one run (float64 arrays of at least one dimension).
    state_names : tuple of str
        Names of the state arrays, as stored in a result (``integral_`` for tacit
        learning's integral).
    scratch_rows : int
        Engines only: rows of the work space the kernel needs.
    """

    fn: Any
    params: tuple = ()
    state: tuple = ()
    state_names: tuple[str, ...] = ()
    scratch_rows: int = 0
