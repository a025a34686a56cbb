"""FEL (a) on centre-out reaching: the kinematic plan and the controller for the force field.

The desired joint trajectory of FEL (a) (Kawato's feedback-error learning
with inverse kinematics) for :class:`~tacitarm.CentreOutTask` is made here,
outside the controller wall, by resolved-rate inverse kinematics over the
whole run (:func:`ik_plan`), and read by
:class:`~tacitarm.controllers.fel_state.StateFELController`, whose
feedforward is linear in basis functions of the desired state and so carries
over from one target to the next.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tacitarm import _validation as v
from tacitarm.arm import kinematics
from tacitarm.arm.model import ArmParams
from tacitarm.controllers.fel_state import DesiredTable, StateFELController, StateFELGains
from tacitarm.experiments.contrasts import ik_rate, rk4_step
from tacitarm.paper import START_POSTURE, paper_arm
from tacitarm.tasks.centre_out import CentreOutTask

__all__ = ["FEL_A_GAINS", "PLAN_STEP", "ik_plan", "make_fel_a"]

#: Row spacing of the plan's table [s].
PLAN_STEP = 0.005
#: FEL (a)'s gains on centre-out reaching: the joint gains of
#: :class:`~tacitarm.controllers.fel_state.StateFELGains` with ``eta = 2`` 1/s (at 0.5 1/s
#: the reach's error falls more slowly, 20 mm against 9 mm RMS after 16 trials).
FEL_A_GAINS = StateFELGains(eta=2.0)


def ik_plan(
    arm: ArmParams,
    task: CentreOutTask,
    duration: float,
    dt: float = PLAN_STEP,
    *,
    neutral: Sequence[float] = START_POSTURE,
    pull: float = 5.0,
    correction: float = 50.0,
) -> DesiredTable:
    """FEL (a)'s desired joint trajectory over a centre-out run: resolved-rate IK.

    ``thetadot = J+ (rdot' + kappa (r' - p)) + alpha (I - J+ J)(theta0 - theta)``
    with ``J+ = J^T (J J^T)^-1``: the minimum-norm joint velocity that moves
    the endpoint along the planned path ``r'`` (with a drift correction of gain
    ``kappa``), plus a pull towards the neutral posture ``theta0`` in the
    Jacobian's null space (gain ``alpha``). Integrated with RK4 at step ``dt``
    from ``theta0`` over ``[0, duration]``. The planned path ``r'`` is the
    task's target, except that during the first trial's hold it moves from the
    start posture's endpoint to the centre along a minimum-jerk path, so that
    the plan starts at rest where the arm starts. The accelerations are the
    central differences of the velocities (one-sided at the ends).

    Parameters
    ----------
    arm : ArmParams
        Only its segment lengths are used (forward kinematics).
    task : CentreOutTask
        The target.
    duration : float
        Length of the plan [s], > 0 (the run's duration).
    dt : float
        Row spacing and integration step [s], > 0 (default 5 ms).
    neutral : sequence of float
        ``theta0`` [rad]: the start and the pull's goal (default (0, 90, 0) deg).
    pull : float
        ``alpha`` [1/s], > 0.
    correction : float
        ``kappa`` [1/s], > 0.

    Returns
    -------
    DesiredTable
        Rows at ``k dt`` up to ``duration``, ``source = "ik-nullspace-centre-out"``.
    """
    if not isinstance(arm, ArmParams):
        raise v.ParameterError(f"arm must be an ArmParams, got {type(arm).__name__}")
    if not isinstance(task, CentreOutTask):
        raise v.ParameterError(f"task must be a CentreOutTask, got {type(task).__name__}")
    T = v.real("duration [s]", duration, positive=True)
    h = v.real("dt [s]", dt, positive=True)
    L = np.asarray(arm.lengths, dtype=float)
    n = arm.n_joints
    q0 = np.array(v.vector("neutral [rad]", neutral, length=n))
    alpha = v.real("pull [1/s]", pull, positive=True)
    kappa = v.real("correction [1/s]", correction, positive=True)
    K = int(np.ceil(T / h - 1e-9)) + 1
    lead = kinematics.endpoint(L, q0) - np.array(task.centre)
    hold = task.hold

    def target(t: float) -> tuple[np.ndarray, np.ndarray]:
        r, rd, _ = task.evaluate(t)
        if hold > 0 and t < hold:
            x = t / hold
            s = x**3 * (10 - 15 * x + 6 * x**2)
            sd = 30 * x**2 * (1 - 2 * x + x**2) / hold
            r = r + (1.0 - s) * lead
            rd = rd - sd * lead
        return r, rd

    def rate(t: float, th: np.ndarray) -> np.ndarray:
        r, rd = target(t)
        return ik_rate(L, th, r, rd, q0, kappa, alpha)

    out_q = np.empty((K, n))
    out_qd = np.empty((K, n))
    q = q0.copy()
    for row in range(K):
        out_q[row] = q
        out_qd[row], q = rk4_step(rate, row * h, q, h)
    out_qdd = np.gradient(out_qd, h, axis=0)
    return DesiredTable(out_q, out_qd, out_qdd, h, "ik-nullspace-centre-out")


def make_fel_a(
    load_kg: float,
    task: CentreOutTask,
    duration: float,
    gains: StateFELGains | None = None,
) -> StateFELController:
    """FEL (a) for the paper's arm on a centre-out run.

    Parameters
    ----------
    load_kg : float
        Hand load [kg] of :func:`~tacitarm.paper.setup.paper_arm`
        (the plan uses only the segment lengths, so the load does not change it).
    task : CentreOutTask
        The run's task (the force-field protocol's).
    duration : float
        The run's duration [s]; the plan covers it.
    gains : StateFELGains, optional
        :data:`FEL_A_GAINS` when omitted.

    Returns
    -------
    StateFELController
    """
    arm = paper_arm(v.real("load_kg [kg]", load_kg, nonnegative=True))
    return StateFELController(
        ik_plan(arm, task, duration), FEL_A_GAINS if gains is None else gains
    )
