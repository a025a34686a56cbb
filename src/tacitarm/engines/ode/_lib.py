"""A ctypes binding of the few functions of the Open Dynamics Engine (ODE) the arm needs.

The shared library is found on first use (never at import): the path in the
environment variable ``TACITARM_ODE_LIBRARY`` if it is set, else
``ctypes.util.find_library("ode")``, else the Debian/Ubuntu soname
``libode.so.8``. The signatures follow the C API of ODE 0.16
(``ode/objects.h``, ``ode/mass.h``, ``ode/odeinit.h``); ``dReal`` must be
``double`` (``dCheckConfiguration("ODE_double_precision")``, the default
build of every distribution's package), else the library is refused.

Where no library is found, :func:`load` raises one
:class:`~tacitarm._validation.ParameterError` that says how to install it.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys
import threading
from ctypes import POINTER, c_char_p, c_double, c_int, c_uint, c_ulong, c_void_p

from tacitarm import _validation as v

__all__ = ["ENV_VAR", "INSTALL_HINT", "DMass", "load"]

#: Environment variable naming the ODE shared library explicitly.
ENV_VAR = "TACITARM_ODE_LIBRARY"

#: How to get the library, on the systems people run tacitarm on.
INSTALL_HINT = (
    "install the ODE shared library: apt install libode8 (Debian/Ubuntu), "
    "dnf install ode (Fedora), brew install ode (macOS), conda install -c conda-forge libode; "
    f"or set {ENV_VAR} to the path of libode (a double-precision build)"
)

dReal = c_double


class DMass(ctypes.Structure):
    """ODE's ``dMass``: mass [kg], centre of mass ``c`` (dVector3, 4 dReal) [m] and
    inertia ``I`` (dMatrix3, 3 rows of 4 dReal, row-major) [kg m^2] about it."""

    _fields_ = [("mass", dReal), ("c", dReal * 4), ("I", dReal * 12)]


#: name -> (restype, argtypes)
_SIGNATURES: dict[str, tuple[object, list[object]]] = {
    "dInitODE2": (c_int, [c_uint]),
    "dCloseODE": (None, []),
    "dAllocateODEDataForThread": (c_int, [c_uint]),
    "dCheckConfiguration": (c_int, [c_char_p]),
    "dGetConfiguration": (c_char_p, []),
    "dWorldCreate": (c_void_p, []),
    "dWorldDestroy": (None, [c_void_p]),
    "dWorldSetGravity": (None, [c_void_p, dReal, dReal, dReal]),
    "dWorldSetERP": (None, [c_void_p, dReal]),
    "dWorldSetCFM": (None, [c_void_p, dReal]),
    "dWorldStep": (c_int, [c_void_p, dReal]),
    "dWorldQuickStep": (c_int, [c_void_p, dReal]),
    "dRandSetSeed": (None, [c_ulong]),
    "dWorldSetQuickStepNumIterations": (None, [c_void_p, c_int]),
    "dWorldGetERP": (dReal, [c_void_p]),
    "dWorldGetCFM": (dReal, [c_void_p]),
    "dWorldGetQuickStepNumIterations": (c_int, [c_void_p]),
    # one threading implementation per world: ODE's default one is shared by every
    # world of the process, and two threads stepping two worlds through it at once
    # abort ("ODE INTERNAL ERROR 1: ... ReleaseAJob()", measured with simulate_batch)
    "dThreadingAllocateSelfThreadedImplementation": (c_void_p, []),
    "dThreadingImplementationGetFunctions": (c_void_p, [c_void_p]),
    "dThreadingFreeImplementation": (None, [c_void_p]),
    "dWorldSetStepThreadingImplementation": (None, [c_void_p, c_void_p, c_void_p]),
    "dMassSetZero": (None, [POINTER(DMass)]),
    "dMassSetParameters": (
        None,
        [POINTER(DMass), dReal, dReal, dReal, dReal, dReal, dReal, dReal, dReal, dReal, dReal],
    ),
    "dMassCheck": (c_int, [POINTER(DMass)]),
    "dMassSetCapsuleTotal": (None, [POINTER(DMass), dReal, c_int, dReal, dReal]),
    "dBodyCreate": (c_void_p, [c_void_p]),
    "dBodySetMass": (None, [c_void_p, POINTER(DMass)]),
    "dBodySetPosition": (None, [c_void_p, dReal, dReal, dReal]),
    "dBodySetRotation": (None, [c_void_p, POINTER(dReal)]),
    "dBodySetLinearVel": (None, [c_void_p, dReal, dReal, dReal]),
    "dBodySetAngularVel": (None, [c_void_p, dReal, dReal, dReal]),
    "dBodySetForce": (None, [c_void_p, dReal, dReal, dReal]),
    "dBodySetTorque": (None, [c_void_p, dReal, dReal, dReal]),
    "dBodyGetPosition": (POINTER(dReal), [c_void_p]),
    "dBodyGetLinearVel": (POINTER(dReal), [c_void_p]),
    "dBodyGetAngularVel": (POINTER(dReal), [c_void_p]),
    "dJointCreateHinge": (c_void_p, [c_void_p, c_void_p]),
    "dJointAttach": (None, [c_void_p, c_void_p, c_void_p]),
    "dJointSetHingeAnchor": (None, [c_void_p, dReal, dReal, dReal]),
    "dJointSetHingeAxis": (None, [c_void_p, dReal, dReal, dReal]),
    "dJointAddHingeTorque": (None, [c_void_p, dReal]),
    "dJointGetHingeAngle": (dReal, [c_void_p]),
    "dJointGetHingeAngleRate": (dReal, [c_void_p]),
}

_lock = threading.Lock()
_lib: ctypes.CDLL | None = None
_path: str | None = None


def _candidates() -> list[str]:
    explicit = os.environ.get(ENV_VAR)
    if explicit:
        return [explicit]
    found = ctypes.util.find_library("ode")
    names = [found] if found else []
    if sys.platform.startswith("linux"):
        names.append("libode.so.8")
    elif sys.platform == "darwin":
        names += ["libode.dylib", "/opt/homebrew/lib/libode.dylib", "/usr/local/lib/libode.dylib"]
    elif sys.platform == "win32":
        names += ["ode_double.dll", "ode.dll"]
    return names


def _open() -> tuple[ctypes.CDLL, str]:
    tried: list[str] = []
    for name in _candidates():
        try:
            lib = ctypes.CDLL(name)
        except OSError as exc:
            tried.append(f"{name} ({exc})")
            continue
        missing = [f for f in _SIGNATURES if not hasattr(lib, f)]
        if missing:
            tried.append(f"{name} (lacks {', '.join(missing[:3])}: not ODE >= 0.13?)")
            continue
        return lib, name
    where = "; tried " + "; ".join(tried) if tried else ""
    raise v.ParameterError(
        f"engine 'ode' needs the Open Dynamics Engine, which was not found{where}. "
        f"To fix it, {INSTALL_HINT}"
    )


def load() -> ctypes.CDLL:
    """The ODE library, loaded, typed and initialised once per process.

    Returns
    -------
    ctypes.CDLL
        With ``restype``/``argtypes`` set for every bound function.

    Raises
    ------
    ParameterError
        Where no ODE library is found or loads, or where its ``dReal`` is not
        double precision; the message says how to install it.
    """
    global _lib, _path
    with _lock:
        if _lib is not None:
            return _lib
        lib, name = _open()
        for fname, (restype, argtypes) in _SIGNATURES.items():
            fn = getattr(lib, fname)
            fn.restype = restype
            fn.argtypes = argtypes
        if not lib.dCheckConfiguration(b"ODE_double_precision"):
            raise v.ParameterError(
                f"engine 'ode' needs ODE built with double precision (dReal = double); {name} "
                f"is not (configuration: {lib.dGetConfiguration().decode(errors='replace')}). "
                f"To fix it, {INSTALL_HINT}"
            )
        if not lib.dInitODE2(0):  # pragma: no cover - ODE's own failure
            raise v.ParameterError(f"ODE ({name}) failed to initialise (dInitODE2)")
        # dCloseODE is bound but never called: worlds may outlive any hook we could
        # run it from, and the operating system reclaims ODE's memory at exit.
        _lib, _path = lib, name
        return lib


def library_path() -> str | None:
    """The name or path the loaded library was opened by (``None`` before :func:`load`)."""
    return _path
