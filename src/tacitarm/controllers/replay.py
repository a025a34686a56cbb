"""Replay a torque table as feedforward, with eq. 1 as feedback.

The table is just numbers indexed by time (for example an optimal-control
solution's torques); the controller holds no model of the arm.

The simulation runs it on the compiled loop through
:meth:`FeedforwardReplayController.kernel`
(:func:`tacitarm.controllers._kernels.replay_step`, whose feedback is the
compiled eq. 1, :func:`~tacitarm.controllers._kernels.task_space_step`);
:meth:`FeedforwardReplayController.compute` is the same rule in numpy (eq. 1
by :func:`~tacitarm.controllers.feedback.eq1_feedback`), used on the
plain-Python path and tied to the kernel by parity tests.
"""

from __future__ import annotations

import numpy as np

from tacitarm import _validation as v
from tacitarm.controllers._kernels import replay_step
from tacitarm.controllers.base import Controller, ControlOutput, Observation
from tacitarm.controllers.feedback import FeedbackController, TaskSpaceGains, eq1_feedback
from tacitarm.kernel import Kernel

__all__ = ["FeedforwardReplayController"]


class FeedforwardReplayController(Controller):
    """Periodic feedforward from a table, plus the paper's feedback (eq. 1).

    Parameters
    ----------
    torques : array_like, shape (K, n)
        Torque held over each of ``K`` equal intervals of one period [N m].
    period : float
        Length of the table's cycle [s].
    gains : TaskSpaceGains
        Gains of the feedback part (eq. 1; ``C`` is not used).
    reference : pair of array_like, shape (K, n) each, optional
        Joint angles [rad] and velocities [rad/s] at the start of each interval.
        When given, ``A`` and ``B`` act on the deviation from this reference
        (linear between nodes) instead of on ``theta - theta0`` and
        ``thetadot``: eq. 1 about an orbit rather than about the neutral posture.
    """

    def __init__(self, torques, period: float, gains: TaskSpaceGains, reference=None) -> None:
        self.torques = v.array("torques [N m]", torques, (None, gains.n_joints)).copy()
        if self.torques.shape[0] < 1:
            raise v.ParameterError("torques [N m] must hold at least one row")
        self.period = v.real("period [s]", period, positive=True)
        self.feedback = FeedbackController(gains)
        self.n_joints = gains.n_joints
        self.reference = None
        if reference is not None:
            shape = self.torques.shape
            q_ref = v.array("reference angles [rad]", reference[0], shape).copy()
            qd_ref = v.array("reference velocities [rad/s]", reference[1], shape).copy()
            self.reference = (q_ref, qd_ref)

    def reset(self) -> None:
        self.feedback.reset()

    def compute(self, obs: Observation) -> ControlOutput:
        K = self.torques.shape[0]
        phase = (obs.t % self.period) / self.period * K
        k = int(np.floor(phase + 1e-9)) % K
        if self.reference is None:
            fb, _ = self.feedback.compute(obs)
        else:
            q_ref, qd_ref = self.reference
            f = phase - np.floor(phase + 1e-9)
            k1 = (k + 1) % K
            qr = (1 - f) * q_ref[k] + f * q_ref[k1]
            qdr = (1 - f) * qd_ref[k] + f * qd_ref[k1]
            fb = eq1_feedback(self.feedback.gains, obs, qr, qdr)
        return ControlOutput(fb, self.torques[k].copy())

    def kernel(self) -> Kernel:
        """The compiled replay (:func:`tacitarm.controllers._kernels.replay_step`).

        ``params = (k, A, B, C, neutral, torques, q_ref, qd_ref, period,
        about_orbit)``; without a reference ``q_ref`` and ``qd_ref`` are zeros
        of the table's shape (unused). ``state`` holds the kernel's three work
        arrays and names none: the replay learns nothing (:meth:`get_state`
        is empty on both paths).
        """
        g = self.feedback.gains
        if self.reference is None:
            q_ref = qd_ref = np.zeros_like(self.torques)
        else:
            q_ref, qd_ref = self.reference
        params = (
            float(g.k),
            np.array(g.A, dtype=float),
            np.array(g.B, dtype=float),
            np.array(g.C, dtype=float),
            np.array(g.neutral, dtype=float),
            np.array(self.torques, dtype=float),
            np.array(q_ref, dtype=float),
            np.array(qd_ref, dtype=float),
            float(self.period),
            self.reference is not None,
        )
        work = tuple(np.zeros(self.n_joints) for _ in range(3))
        return Kernel(replay_step, params, work, ())

    def describe(self) -> dict:
        """Kind, period and feedback gains, as stored with a result."""
        return {
            "kind": "feedforward_replay",
            "period": self.period,
            "intervals": int(self.torques.shape[0]),
            "about_orbit": self.reference is not None,
            "gains": self.feedback.gains.to_dict(),
        }
