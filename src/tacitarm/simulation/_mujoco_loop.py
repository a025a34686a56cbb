"""The compiled closed loop on MuJoCo: our controller kernel, MuJoCo's ``mj_step``.

``mj_step`` is called from machine code through ``ctypes`` on the same
``libmujoco`` the ``mujoco`` package loaded, with the addresses of its
``mjModel`` and ``mjData``; joint state and motor controls are read and
written through numpy views of ``mjData``. No Python runs per step. Because
the function pointer is a run-time constant, numba cannot cache this loop on
disk: it is compiled once per process (under a second, see the benchmark).
"""

from __future__ import annotations

import ctypes
import glob
import os

from numba import njit

from tacitarm.simulation._fastloop import OK, loop_buffers, observe_control_record, state_ok


def _load_mj_step():
    import mujoco

    libs = sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco.so*")))
    libs += sorted(glob.glob(os.path.join(os.path.dirname(mujoco.__file__), "libmujoco*.dylib")))
    if not libs:  # pragma: no cover - platform dependent
        return None
    fn = ctypes.CDLL(libs[0]).mj_step
    # the pointers travel as size_t, which has the same calling convention
    fn.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
    fn.restype = None
    return fn


mj_step = _load_mj_step()
AVAILABLE = mj_step is not None


@njit(nogil=True, error_model="numpy")
def mujoco_closed_loop(n, model_ptr, data_ptr, qpos, qvel, ctrl, lengths, dt, n_steps, gains,
                       target, max_speed, out, status):  # fmt: skip
    """Run ``n_steps`` steps; argument groups and ``status`` as in :mod:`._fastloop`."""
    buffers = loop_buffers(n, target[2], dt)
    tau = buffers[8]
    status[0] = OK
    status[1] = n_steps
    status[2] = -1
    for j in range(n_steps):
        observe_control_record(n, j, dt, lengths, qpos, qvel, buffers, gains, target, out)
        for i in range(n):
            ctrl[i] = tau[i]
        mj_step(model_ptr, data_ptr)
        if not state_ok(n, j, qpos, qvel, max_speed, status):
            return
