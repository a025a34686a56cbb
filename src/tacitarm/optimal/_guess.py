"""The periodic problem's first guess, and the check that its target can be reached.

Part of :mod:`tacitarm.optimal.periodic`: the guess of the nodes by damped
least-squares inverse kinematics along the target, their periodic
derivatives, and the workspace check made before any problem is built.
"""

from __future__ import annotations

import numpy as np

from tacitarm import _validation as v
from tacitarm.arm import inverse
from tacitarm.arm.model import ArmParams
from tacitarm.tasks.line import LineTask

__all__ = ["check_reachable", "ik_guess", "periodic_derivative"]


def check_reachable(arm: ArmParams, task: LineTask) -> None:
    """Raise a ParameterError when ``task``'s target leaves ``arm``'s workspace [m]."""
    L = arm.lengths
    r_max = float(L.sum())
    r_min = max(0.0, float(np.max(2 * L - L.sum())))
    ts = np.linspace(0.0, task.period, 400, endpoint=False)
    d = np.linalg.norm(task.target(ts), axis=1)
    if d.max() > r_max or d.min() < r_min:
        raise v.ParameterError(
            f"task: the target moves between {d.min():.4g} m and {d.max():.4g} m from the "
            f"shoulder, but the arm reaches only between {r_min:.4g} m and {r_max:.4g} m; "
            "no motion can follow it, so there is no optimal control to find"
        )


def ik_guess(arm: ArmParams, targets: np.ndarray, q_start) -> np.ndarray:
    """Damped least-squares IK along the nodes, pulled towards ``q_start`` in the null space.

    ``targets`` are the nodes' endpoint targets [m] (shape ``(N, 2)``),
    ``q_start`` the posture [rad] the first node starts from; returns the
    nodes' postures [rad], shape ``(N, n_joints)``.
    """
    return inverse.dls_path(arm.lengths, targets, q_start, pull=0.05, damping=1e-6)


def periodic_derivative(x: np.ndarray, h: float) -> np.ndarray:
    """Central difference of the periodic samples ``x`` a step ``h`` [s] apart ([x]/s)."""
    return (np.roll(x, -1, axis=0) - np.roll(x, 1, axis=0)) / (2 * h)
