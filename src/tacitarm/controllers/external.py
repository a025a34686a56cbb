"""The ``"external"`` controller: it commands nothing, so the torque comes from outside.

With it a :class:`tacitarm.Session` (or a Gymnasium environment built on one)
drives the arm with the external torque it is given at each call alone; with
any other controller that torque is a residual on top of the controller's own.
"""

from __future__ import annotations

from numba import njit

from tacitarm.controllers.base import CONTROLLERS, Controller, ControlOutput, Observation
from tacitarm.kernel import Kernel

__all__ = ["ExternalTorque"]


@njit(nogil=True, error_model="numpy", inline="always")
def zero_step(n, t, dt, q, qd, p, jac, r, rd, rdd, params, state, fb, ff):  # pragma: no cover
    """The controller kernel that commands zero feedback and feedforward torque [N m]."""
    for i in range(n):
        fb[i] = 0.0
        ff[i] = 0.0


class ExternalTorque(Controller):
    """A controller that commands zero torque [N m]: the plant gets only external torques.

    It senses nothing and learns nothing. In :func:`tacitarm.simulate` alone
    the arm falls under gravity; in a :class:`tacitarm.Session` it carries the
    torque given to :meth:`tacitarm.Session.advance`.
    """

    def compute(self, obs: Observation) -> ControlOutput:
        """Zero feedback and feedforward torque [N m] of the observation's size."""
        zero = obs.q * 0.0
        return ControlOutput(zero, zero.copy())

    def kernel(self) -> Kernel:
        """:func:`zero_step`, without parameters or state."""
        return Kernel(zero_step, (0.0,), ())

    def describe(self) -> dict:
        """``{"kind": "external"}``."""
        return {"kind": "external"}


CONTROLLERS.register(
    "external",
    ExternalTorque,
    description="no command of its own: the torque comes from outside (a Session, an agent)",
    summary=lambda gains: "external (torque from outside)",
)
