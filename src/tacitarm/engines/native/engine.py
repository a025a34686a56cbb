"""tacitarm's own compiled engine."""

from __future__ import annotations

import numpy as np

from tacitarm import _validation as v
from tacitarm.arm.model import ArmParams
from tacitarm.engines.base import ENGINES, Engine
from tacitarm.engines.native import _kernels
from tacitarm.kernel import Kernel
from tacitarm.model import lumped

__all__ = ["NativeEngine"]

INTEGRATOR_CODES = {"semi_implicit_euler": _kernels.SEMI_IMPLICIT_EULER, "rk4": _kernels.RK4}


class NativeEngine(Engine):
    """Exact rigid-body dynamics of the n-link chain, compiled with numba.

    Parameters
    ----------
    arm : ArmParams
        The plant.
    dt : float
        Integration step [s] (the paper's setting is 0.001).
    integrator : {"semi_implicit_euler", "rk4"}
        Semi-implicit (symplectic) Euler updates the velocity first and moves
        the position with the new velocity (first order); ``"rk4"`` is the
        classical fourth-order Runge-Kutta method. In both the torque is held
        constant over the step.
    """

    name = "native"
    integrators = tuple(INTEGRATOR_CODES)

    def __init__(self, arm: ArmParams, dt: float = 1e-3, integrator: str = "semi_implicit_euler"):
        super().__init__(arm, dt, integrator)
        lp = lumped(arm)
        n = arm.n_joints
        # writeable copies: numba generates slower code for read-only arrays
        self.model_arrays = (
            np.array(lp.H, order="C"),
            np.array(lp.G),
            np.array(lp.inertia),
            float(lp.gravity),
            np.array(lp.armature, order="C"),
            np.array(lp.damping),
        )
        self.integrator_code = INTEGRATOR_CODES[self.integrator]
        self._q = np.zeros(n)
        self._qd = np.zeros(n)
        self._s = np.empty(n)
        self._c = np.empty(n)
        self._scratch = np.empty((9, n))
        self._work = np.empty((n + 3, n))
        self._tau = np.zeros(n)

    def reset(self, q, qd) -> None:
        self._q[:] = self._check_state("q [rad]", q)
        self._qd[:] = self._check_state("qd [rad/s]", qd)

    def step(self, tau) -> None:
        self._tau[:] = v.array("tau [N m]", tau, (self.arm.n_joints,))
        H, G, inertia, g, Ja, bd = self.model_arrays
        n = self.arm.n_joints
        _kernels.python_path_step(
            n,
            H,
            G,
            inertia,
            g,
            Ja,
            bd,
            self.integrator_code,
            self.dt,
            self._q,
            self._qd,
            self._tau,
            self._s,
            self._c,
            self._scratch,
            self._work,
        )

    def kernel(self) -> Kernel:
        """The compiled step; ``params = (H, G, inertia, gravity, armature, damping)``."""
        fn = (
            _kernels.native_euler_step
            if self.integrator_code == _kernels.SEMI_IMPLICIT_EULER
            else _kernels.native_rk4_step
        )
        rows = _kernels.scratch_rows(self.integrator_code, self.arm.n_joints)
        return Kernel(fn, self.model_arrays, scratch_rows=rows)

    @property
    def q(self) -> np.ndarray:
        return self._q.copy()

    @property
    def qd(self) -> np.ndarray:
        return self._qd.copy()


# Step costs measured on 64 runs of 70 s, 2 threads: RK4 2.9-3.0 times the Euler step.
ENGINES.register(
    "native",
    NativeEngine,
    description="tacitarm's own exact rigid-body engine, compiled",
    costs={"semi_implicit_euler": 1.0, "rk4": 3.0},
)
