"""MuJoCo's ``mj_step`` as an engine kernel of the contract (:mod:`tacitarm.kernel`).

The kernel calls ``mj_step`` of the ``libmujoco`` that the ``mujoco``
package loaded, by symbol name: the library is loaded into LLVM's symbol
table once (:func:`llvmlite.binding.load_library_permanently`) and
``mj_step`` is declared as an external function, so that the generated
loops that call it hold no run-time addresses and numba can cache them on
disk like any other loop. The run's ``mjModel``, ``mjData`` and the
``qpos``, ``qvel`` and ``ctrl`` arrays travel as integer addresses in the
kernel's parameters, one set per run, so that runs in a batch step their
own data in parallel.
"""

from __future__ import annotations

import functools
import glob
import os

import llvmlite.binding as llvm
from numba import njit, types

from tacitarm.engines._pointers import f64ptr, voidptr


def _library() -> str | None:
    import mujoco

    here = os.path.dirname(mujoco.__file__)
    libs = sorted(glob.glob(os.path.join(here, "libmujoco.so*")))
    libs += sorted(glob.glob(os.path.join(here, "libmujoco*.dylib")))
    return libs[0] if libs else None


@functools.cache
def available() -> bool:
    """Whether MuJoCo's shared library is there; the first call loads its symbols.

    Called when a MuJoCo engine builds its kernel, so that importing tacitarm
    does not import MuJoCo (about half a second).
    """
    library = _library()
    if library is None:  # pragma: no cover - platform dependent
        return False
    llvm.load_library_permanently(library)
    return True


_mj_step = types.ExternalFunction("mj_step", types.void(types.voidptr, types.voidptr))


@njit(nogil=True, error_model="numpy", inline="always")
def mujoco_step(n, dt, q, qd, tau, s, c, params, scratch):
    """One ``mj_step`` under ``tau`` [N m]; ``params = (model, data, qpos, qvel, ctrl)`` addresses.

    ``q`` and ``qd`` are read back from ``mjData`` after the step; the
    integrator and ``dt`` are those of the ``mjModel``.
    """  # pragma: no cover - compiled
    model, data, qpos, qvel, ctrl = params
    pq = f64ptr(qpos)
    pv = f64ptr(qvel)
    pc = f64ptr(ctrl)
    for i in range(n):
        pc[i] = tau[i]
    _mj_step(voidptr(model), voidptr(data))
    for i in range(n):
        q[i] = pq[i]
        qd[i] = pv[i]
