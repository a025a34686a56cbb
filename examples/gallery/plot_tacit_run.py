"""
One tacit learning run at 0.5 kg
================================

The paper's 0.5 kg run of tacit learning (eq. 2): the 30 % arm follows the
target up and down the line of eq. 3 for 70 s. :func:`tacitarm.cycle_metrics`
gives one row per 2 s cycle; the plots of :mod:`tacitarm.plots` take the
result or its metrics and an axis.
"""

import matplotlib.pyplot as plt

import tacitarm as ta
from tacitarm.paper import START_POSTURE, paper_arm, paper_gains, paper_task
from tacitarm.plots import plot_cycle_metrics, plot_endpoint_trajectory

arm = paper_arm(load_kg=0.5)  # the load as the paper states it, simulated at 30 %
controller = ta.TacitLearningController(paper_gains())
res = ta.simulate(arm, controller, paper_task(), START_POSTURE, duration=70.0)
m = ta.cycle_metrics(res)
print("status:", res.status, "| cycles:", len(m))

# %%
# The first and the last cycles: the error falls while the feedforward
# share of the energy grows.
for i in (0, 1, 2, len(m) - 2, len(m) - 1):
    print(
        f"cycle ending {m.t_end[i]:4.0f} s: error {m.error_rms[i]:.4f} m, "
        f"energy {m.energy[i]:6.2f} J, FF share {m.share_ff[i]:6.1%}, "
        f"FB share {m.share_fb[i]:6.1%}"
    )

# %%
# Figs. 7 and 8 of the paper: per-cycle error, energy (total, FF, FB) and
# energy per joint.
plot_cycle_metrics(m, joint_names=arm.joint_names)
plt.gcf().suptitle("tacit learning, 0.5 kg")

# %%
# Fig. 3: the endpoint's path coloured by time.
fig, ax = plt.subplots(figsize=(5, 5), layout="constrained")
plot_endpoint_trajectory(res, ax=ax)
ax.set_title("endpoint path, tacit learning, 0.5 kg")
plt.show()
