"""ODE's stepper as an engine kernel of the contract (:mod:`tacitarm.kernel`).

As for MuJoCo (:mod:`tacitarm.engines.mujoco._kernels`), the ODE library the
binding opened is loaded into LLVM's symbol table once
(:func:`llvmlite.binding.load_library_permanently`) and its functions are
declared as external functions by symbol name, so that the generated loops
hold no run-time addresses and numba caches them on disk. The run's world and
the address of its array of hinge joints travel as integers in the kernel's
parameters, one set per run.
"""

from __future__ import annotations

import functools
import math

import llvmlite.binding as llvm
from numba import njit, types

from tacitarm.engines._pointers import i64ptr, voidptr
from tacitarm.engines.ode import _lib

_TWO_PI = 2.0 * math.pi

#: The seed of ODE's global random generator before each quick step: the quick
#: stepper reorders its constraints at random, so without it a run's last digits
#: depend on how many quick steps the process took before (measured: 1e-10 rad
#: after 10 s); with it, the same run gives the same bits.
QUICK_SEED = 0


@functools.cache
def available() -> bool:
    """Whether ODE's symbols could be loaded for the compiled loop (after :func:`_lib.load`)."""
    path = _lib.library_path()
    if path is None:  # pragma: no cover - the engine loads the library first
        return False
    try:
        llvm.load_library_permanently(path)
    except RuntimeError:  # pragma: no cover - platform dependent
        return False
    return True


_v = types.voidptr
_add_torque = types.ExternalFunction("dJointAddHingeTorque", types.void(_v, types.float64))
_world_step = types.ExternalFunction("dWorldStep", types.int32(_v, types.float64))
_quick_step = types.ExternalFunction("dWorldQuickStep", types.int32(_v, types.float64))
_rand_set_seed = types.ExternalFunction("dRandSetSeed", types.void(types.uint64))
_angle = types.ExternalFunction("dJointGetHingeAngle", types.float64(_v))
_rate = types.ExternalFunction("dJointGetHingeAngleRate", types.float64(_v))


@njit(nogil=True, error_model="numpy", inline="always")
def ode_step(n, dt, q, qd, tau, s, c, params, scratch):
    """One ODE step under ``tau`` [N m]; ``params = (world, joints, damping, quick)``.

    ``world`` is the ``dWorldID`` and ``joints`` the address of the engine's
    ``n`` hinge ``dJointID``; ``damping`` [N m s/rad] per joint; ``quick``
    selects ``dWorldQuickStep``, whose random constraint order is drawn from
    ODE's one global generator, seeded to :data:`QUICK_SEED` before each step.
    ``q`` is unwrapped to the turn nearest its
    previous value, ``qd`` read from the hinges.
    """  # pragma: no cover - compiled
    world, joints, damping, quick = params
    pj = i64ptr(joints)
    for i in range(n):
        _add_torque(voidptr(pj[i]), tau[i] - damping[i] * qd[i])
    if quick:
        _rand_set_seed(QUICK_SEED)  # the stepper's constraint order: the same every step
        _quick_step(voidptr(world), dt)
    else:
        _world_step(voidptr(world), dt)
    for i in range(n):
        joint = voidptr(pj[i])
        a = _angle(joint)
        q[i] = a + _TWO_PI * math.floor((q[i] - a) / _TWO_PI + 0.5)
        qd[i] = _rate(joint)
