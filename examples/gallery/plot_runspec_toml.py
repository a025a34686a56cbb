"""
A run from TOML text, and a sweep of the learning gain
======================================================

:class:`tacitarm.RunSpec` is the one description of a run: the ``[run]``
table of an experiment file, checked, with every key left out set to the
paper's value. It reads TOML text, writes it back exactly, and
:func:`tacitarm.simulate` runs it.
"""

import matplotlib.pyplot as plt

import tacitarm as ta

text = """
[run]
controller = "tacit"
load_kg = 0.5
duration_s = 40.0

[run.gains]
C = 0.2

[run.task]
kind = "line"
tilt_deg = -10.0
"""
spec = ta.RunSpec.from_toml(text)
print(spec.describe())
print("round trip exact:", ta.RunSpec.from_toml(spec.to_toml()) == spec)

# %%
# ``replace`` returns a checked copy; a mistake names its key.
try:
    spec.replace(gains={"C": -1.0})
except ta.ParameterError as exc:
    print("ParameterError:", exc)

# %%
# One run, then a sweep of C through :func:`tacitarm.simulate_batch`, which
# takes run specs too.
res = ta.simulate(spec)
m = ta.cycle_metrics(res)
print(f"status: {res.status}; last cycle: {m.error_rms[-1]:.4f} m, {m.energy[-1]:.2f} J")

gains_C = [0.05, 0.1, 0.15, 0.2, 0.3, 0.4]
out = ta.simulate_batch([spec.replace(gains={"C": c}) for c in gains_C])
last = out.cycles().groupby("run").last()
print(last[["error_rms_m", "energy_j", "share_fb"]].round(4).to_string())

fig, ax = plt.subplots(figsize=(6, 3.5), layout="constrained")
ax.plot(gains_C, last["error_rms_m"], marker="o")
ax.set_xlabel("learning gain C [1/s]")
ax.set_ylabel("last-cycle RMS error [m]")
ax.set_title("tacit learning at 0.5 kg, line tilted by -10 deg, 40 s")
plt.show()
