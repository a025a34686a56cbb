"""Model-based feedback baselines: they are handed a :class:`PlantModel` explicitly.

These are the only controllers allowed to hold a model; they live here, not in
:mod:`tacitarm.controllers`, so that the model-free controllers cannot import it.
"""

from __future__ import annotations

import math

import numpy as np

from tacitarm import _validation as v
from tacitarm.controllers.base import Controller, ControlOutput, Observation
from tacitarm.controllers.feedback import FeedbackController, TaskSpaceGains
from tacitarm.optimal.model import PlantModel
from tacitarm.tasks.line import LineTask

__all__ = ["ComputedTorqueController", "GravityCompensatedPD"]


class GravityCompensatedPD(Controller):
    """Eq. 1 plus exact gravity compensation ``g(q)`` (reported as feedforward).

    Parameters
    ----------
    gains : TaskSpaceGains
        Feedback gains (eq. 1).
    model : PlantModel
        The plant's model, given explicitly.
    """

    def __init__(self, gains: TaskSpaceGains, model: PlantModel) -> None:
        if not isinstance(model, PlantModel):
            raise v.ParameterError(f"model must be a PlantModel, got {type(model).__name__}")
        self.feedback = FeedbackController(gains)
        self.model = model
        self.n_joints = gains.n_joints

    def reset(self) -> None:
        self.feedback.reset()

    def compute(self, obs: Observation) -> ControlOutput:
        fb, _ = self.feedback.compute(obs)
        return ControlOutput(fb, self.model.gravity(obs.q))


class ComputedTorqueController(Controller):
    """Task-space computed torque (inverse dynamics with the exact model).

    ``qdd* = J^+ (r'' + kd (r' - p') + kp (r - p) - J' qd) + (I - J^+ J) (-kn qd)``,
    ``tau = M(q) qdd* + C(q, qd) qd + g(q)``. The feedforward part is the model
    torque for ``J^+ r''`` alone; the rest is reported as feedback.

    Parameters
    ----------
    model : PlantModel
    task : LineTask
        The target's velocity and acceleration come from it.
    kp : float
        Task-space stiffness per unit mass [1/s^2].
    kd : float
        Task-space damping per unit mass [1/s].
    kn : float
        Null-space velocity damping [1/s].
    """

    def __init__(
        self,
        model: PlantModel,
        task: LineTask,
        kp: float = 400.0,
        kd: float = 40.0,
        kn: float = 10.0,
    ) -> None:
        if not isinstance(model, PlantModel):
            raise v.ParameterError(f"model must be a PlantModel, got {type(model).__name__}")
        self.model, self.task = model, task
        self.kp = v.real("kp [1/s^2]", kp, nonnegative=True)
        self.kd = v.real("kd [1/s]", kd, nonnegative=True)
        self.kn = v.real("kn [1/s]", kn, nonnegative=True)
        self.n_joints = model.arm.n_joints

    def compute(self, obs: Observation) -> ControlOutput:
        task = self.task
        w = 2 * math.pi * task.frequency
        arg = w * obs.t + task.phase
        rd = math.cos(arg) * w * task.amplitude
        rdd = -math.sin(arg) * w * w * task.amplitude
        J = obs.jacobian
        qd = obs.qd
        # Jdot qd = sum_l L_l w_l^2 (-sin phi_l, cos phi_l), w_l the absolute velocities
        lengths = self.model.arm.lengths
        phi = np.cumsum(obs.q)
        w_abs = np.cumsum(qd)
        jdqd = np.array(
            [np.sum(-lengths * np.sin(phi) * w_abs**2), np.sum(lengths * np.cos(phi) * w_abs**2)]
        )
        Jp = np.linalg.pinv(J)
        pd = J @ qd
        e = obs.target - obs.endpoint
        n = self.n_joints
        qdd_ff = Jp @ rdd
        qdd = Jp @ (rdd + self.kd * (rd - pd) + self.kp * e - jdqd) + (np.eye(n) - Jp @ J) @ (
            -self.kn * qd
        )
        tau = self.model.inverse_dynamics(obs.q, qd, qdd)
        ff = self.model.mass_matrix(obs.q) @ qdd_ff
        return ControlOutput(tau - ff, ff)
