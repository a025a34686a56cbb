"""
Your own controller, registered and run
=======================================

A controller is a class with ``compute(obs)`` returning the feedback and
feedforward torques; it sees the observation (time, joint angles and
velocities, the endpoint, its Jacobian, the target) and nothing of the
arm's masses. Registered in :data:`tacitarm.CONTROLLERS` with a parameter
schema (:class:`tacitarm.Param`), it can be named by an experiment file and
a :class:`tacitarm.RunSpec`, checked like the built-in controllers.

Given a ``kernel()`` (the same law as a numba function with the controller
signature of :mod:`tacitarm.kernel`) it runs inside the compiled loop;
without one, on the plain-Python loop. ``examples/own_controller.py`` is a
longer compiled controller, task-space PD with the target's velocity fed
forward.
"""

import matplotlib.pyplot as plt
import numpy as np
from numba import njit

import tacitarm as ta
from tacitarm.plots import plot_endpoint_trajectory


@njit(nogil=True, inline="always")
def joint_hold_step(n, t, dt, q, qd, p, jac, r, rd, rdd, params, state, fb, ff):
    """``fb = -kp (q - hold) - kd qd`` [N m]; no feedforward."""
    kp, kd, hold = params
    for i in range(n):
        fb[i] = -kp * (q[i] - hold[i]) - kd * qd[i]
        ff[i] = 0.0


class JointHold(ta.Controller):
    """Joint-space PD about a posture: ``tau = -kp (q - q_hold) - kd qd`` [N m]."""

    def __init__(self, kp, kd, hold_deg):
        self.kp, self.kd = kp, kd
        self.hold = np.radians(hold_deg)

    def compute(self, obs):
        fb = -self.kp * (np.asarray(obs.q) - self.hold) - self.kd * np.asarray(obs.qd)
        return ta.ControlOutput(fb, np.zeros_like(fb))

    def kernel(self):
        return ta.Kernel(joint_hold_step, (float(self.kp), float(self.kd), self.hold))


ta.CONTROLLERS.register(
    "joint_hold",
    JointHold,
    params=(
        ta.Param("kp", "real", "N m/rad", 2.0, minimum=0.0, doc="joint stiffness"),
        ta.Param("kd", "real", "N m s/rad", 0.2, minimum=0.0, doc="joint damping"),
        ta.Param("hold_deg", "vector", "deg", lambda n: [0.0, 90.0] + [0.0] * (n - 2)),
    ),
    description="joint-space PD about a posture",
    replace=True,
)
print(ta.CONTROLLERS["joint_hold"].describe())

# %%
# The schema checks its keys like any other part's.
try:
    ta.RunSpec(controller="joint_hold", gains={"kp": -1.0})
except ta.ParameterError as exc:
    print("ParameterError:", exc)

# %%
# A 6 s run from a run spec; the result says which loop ran it.
spec = ta.RunSpec(controller="joint_hold", gains={"kp": 3.0}, duration_s=6.0, record="full")
res = ta.simulate(spec)
print("path:", res.settings["path"], "| status:", res.status)

fig, ax = plt.subplots(figsize=(5, 5), layout="constrained")
plot_endpoint_trajectory(res, ax=ax)
ax.set_title("joint_hold, 6 s")
plt.show()
