"""The desired joint trajectories of feedback-error learning, made outside the controller.

Part of :mod:`tacitarm.experiments.contrasts` (which re-exports every name
here): FEL (a)'s, by inverse kinematics with a null-space pull to the neutral
posture (:func:`ik_desired`, forward kinematics only), and FEL (b)'s, the
minimum-energy periodic optimum (:func:`optimal_desired`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from tacitarm import _validation as v
from tacitarm.arm import inverse, kinematics
from tacitarm.arm.model import ArmParams
from tacitarm.controllers.fel import DesiredTrajectory
from tacitarm.paper import START_POSTURE
from tacitarm.tasks.line import LineTask

#: Rows of the desired-trajectory tables [-].
DESIRED_NODES = 400


# --- desired trajectories (outside the controller wall) ---------------------------------
def ik_rate(
    lengths: np.ndarray,
    th: np.ndarray,
    r: np.ndarray,
    rd: np.ndarray,
    neutral: np.ndarray,
    correction: float,
    pull: float,
) -> np.ndarray:
    """Joint velocities [rad/s] of the kinematic plan (resolved rate with a null-space pull).

    ``J^+ (rd + kappa (r - p)) + alpha (I - J^+ J) (theta0 - theta)`` at the
    angles ``th`` [rad], for the target ``r`` [m] moving at ``rd`` [m/s], with
    ``J^+`` the pseudo-inverse of the endpoint Jacobian, ``kappa`` =
    ``correction`` [1/s] and ``alpha`` = ``pull`` [1/s] towards ``neutral`` [rad].
    """
    p, J = kinematics.endpoint_and_jacobian(lengths, th)
    Jp = J.T @ np.linalg.inv(J @ J.T)
    e = r - p
    return Jp @ (rd + correction * e) + pull * (np.eye(th.shape[0]) - Jp @ J) @ (neutral - th)


def rk4_step(
    rate: Callable[[float, np.ndarray], np.ndarray], t: float, q: np.ndarray, h: float
) -> tuple[np.ndarray, np.ndarray]:
    """One classical RK4 step of ``dq/dt = rate(t, q)``.

    Returns the rate at ``t`` and ``q`` at ``t + h`` (``h`` [s]).
    """
    k1 = rate(t, q)
    k2 = rate(t + h / 2, q + h / 2 * k1)
    k3 = rate(t + h / 2, q + h / 2 * k2)
    k4 = rate(t + h, q + h * k3)
    return k1, q + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def ik_desired(
    arm: ArmParams,
    task: LineTask,
    *,
    neutral: Sequence[float] = START_POSTURE,
    nodes: int = DESIRED_NODES,
    pull: float = 5.0,
    correction: float = 50.0,
    warmup_cycles: int = 3,
    substeps: int = 1,
) -> DesiredTrajectory:
    """FEL (a)'s desired joint trajectory: resolved-rate inverse kinematics.

    ``thetadot = J+ (rdot + kappa (r - p)) + alpha (I - J+ J)(theta0 - theta)``
    with ``J+ = J^T (J J^T)^-1`` the pseudo-inverse of the endpoint Jacobian:
    the minimum-norm joint velocity that moves the endpoint along the target
    (with a correction of the drift, gain ``kappa``), plus a pull towards the
    neutral posture ``theta0`` in the Jacobian's null space (gain ``alpha``),
    which resolves the redundancy without moving the endpoint. Integrated
    with RK4 from ``theta0`` over ``warmup_cycles`` periods, until the motion
    repeats, and sampled over one more.

    Parameters
    ----------
    arm : ArmParams
        Only its segment lengths are used (forward kinematics).
    task : LineTask
        The target path; its period is the table's.
    neutral : sequence of float
        ``theta0`` [rad], the start and the null-space pull's goal (the paper's
        neutral posture (0, 90, 0) deg by default).
    nodes : int
        Rows of the table, >= 8.
    pull : float
        ``alpha`` [1/s], > 0.
    correction : float
        ``kappa`` [1/s], > 0.
    warmup_cycles : int
        Periods integrated before the sampled one, >= 1.
    substeps : int
        RK4 steps per row, >= 1.

    Returns
    -------
    DesiredTrajectory
        With ``source = "ik-nullspace"``.
    """
    if not isinstance(arm, ArmParams):
        raise v.ParameterError(f"arm must be an ArmParams, got {type(arm).__name__}")
    if not isinstance(task, LineTask):
        raise v.ParameterError(f"task must be a LineTask, got {type(task).__name__}")
    L = np.asarray(arm.lengths, dtype=float)
    n = arm.n_joints
    q = np.array(v.vector("neutral [rad]", neutral, length=n))
    q0 = q.copy()
    K = v.integer("nodes", nodes, minimum=8)
    alpha = v.real("pull [1/s]", pull, positive=True)
    kappa = v.real("correction [1/s]", correction, positive=True)
    warm = v.integer("warmup_cycles", warmup_cycles, minimum=1)
    sub = v.integer("substeps", substeps, minimum=1)
    T = task.period
    h = T / (K * sub)

    # the target at each RK4 step's start, middle and end (compiled: tacitarm.arm.inverse)
    t = np.arange((warm + 1) * K * sub) * h
    R, RD, _ = task.evaluate(np.stack([t, t + h / 2, t + h], axis=1))
    out_q, out_qd = inverse.resolved_rate_path(
        L,
        q,
        q0,
        correction=kappa,
        pull=alpha,
        h=h,
        targets=R,
        velocities=RD,
        first_row=warm * K * sub,
        every=sub,
        rows=K,
    )
    return DesiredTrajectory(out_q, out_qd, T, "ik-nullspace")


def ik_residuals(desired: DesiredTrajectory, arm: ArmParams, task: LineTask) -> dict[str, float]:
    """How good a desired trajectory is as a kinematic plan.

    Returns the RMS distance [m] of its endpoint from the target at the rows
    (``endpoint_rms_m``) and the RMS distance [rad] of its joint angles from
    the neutral posture (``neutral_rms_rad``).
    """
    t = np.arange(desired.nodes) * desired.period / desired.nodes
    p = kinematics.endpoint(arm.lengths, desired.q)
    e = p - task.target(t)
    return {
        "endpoint_rms_m": float(np.sqrt(np.mean(np.sum(e * e, axis=1)))),
        "neutral_rms_rad": float(
            np.sqrt(np.mean(np.sum((desired.q - np.array(START_POSTURE)) ** 2, axis=1)))
        ),
    }


def optimal_desired(solution: Any, *, nodes: int = DESIRED_NODES) -> DesiredTrajectory:
    """FEL (b)'s desired joint trajectory from a minimum-energy optimum.

    Parameters
    ----------
    solution : OptimalSolution
        From :func:`tacitarm.optimal.periodic.solve_periodic` (angles [rad] and
        velocities [rad/s] at its ``N`` nodes over one period).
    nodes : int
        Rows of the table, >= 8.

    Returns
    -------
    DesiredTrajectory
        The nodes resampled onto ``nodes`` rows by periodic cubic Hermite
        interpolation (the solver's angles and velocities at each node), with
        ``source = "optimal-<cost>"``.
    """
    for name in ("q", "qd", "t", "period", "settings"):
        if not hasattr(solution, name):
            raise v.ParameterError(
                f"solution must be an OptimalSolution (from solve_periodic), "
                f"got {type(solution).__name__} without {name!r}"
            )
    K = v.integer("nodes", nodes, minimum=8)
    qn, qdn = np.asarray(solution.q, dtype=float), np.asarray(solution.qd, dtype=float)
    N, T = qn.shape[0], float(solution.period)
    h = T / N
    s = np.arange(K) / K * N
    k = np.floor(s + 1e-12).astype(int) % N
    u = (s - np.floor(s + 1e-12))[:, None]
    k1 = (k + 1) % N
    h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
    h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
    q = h00 * qn[k] + h10 * h * qdn[k] + h01 * qn[k1] + h11 * h * qdn[k1]
    d00, d10 = (6 * u**2 - 6 * u) / h, 3 * u**2 - 4 * u + 1
    d01, d11 = (-6 * u**2 + 6 * u) / h, 3 * u**2 - 2 * u
    qd = d00 * qn[k] + d10 * qdn[k] + d01 * qn[k1] + d11 * qdn[k1]
    return DesiredTrajectory(q, qd, T, f"optimal-{solution.settings.cost}")
