"""
PD against tacit learning, cycle by cycle
=========================================

The same arm and line under PD feedback (eq. 1) and under tacit learning
(eq. 2, the same feedback plus ``C`` times its integral), at both of the
paper's loads. :func:`tacitarm.simulate_batch` runs the four at once and
keeps only the per-cycle metrics (``record="cycles"``).
"""

import matplotlib.pyplot as plt

import tacitarm as ta
from tacitarm.paper import START_POSTURE, paper_arm, paper_gains, paper_task

runs, labels = [], []
for load in (0.0, 0.5):
    for name, cls in (("PD", ta.FeedbackController), ("tacit", ta.TacitLearningController)):
        ctrl = cls(paper_gains())
        runs.append(ta.Run(paper_arm(load), ctrl, paper_task(), START_POSTURE, 70.0))
        labels.append(f"{name}, {load:g} kg")
out = ta.simulate_batch(runs, record="cycles")
print(out.runs_table()[["run", "status"]].to_string(index=False))

# %%
# The last cycle of each run.
fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
for i, label in enumerate(labels):
    m = out.segment_metrics(i)
    print(f"{label:12s} last cycle: error {m.error_rms[-1]:.4f} m, energy {m.energy[-1]:.2f} J")
    ax.plot(m.t_end, m.error_rms, marker="o", ms=3, label=label)
ax.set_xlabel("end of cycle [s]")
ax.set_ylabel("RMS error [m]")
ax.set_yscale("log")
ax.legend()
ax.set_title("endpoint error per 2 s cycle")
plt.show()
