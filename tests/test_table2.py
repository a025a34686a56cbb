"""Table 2's digits, pinned from the plain-Python replay, now that its replays run compiled.

The values below are ``tacitarm reproduce table2 --format json`` as it was
when every replay ran on the plain-Python loop (before the replay had a
kernel). The compiled replay rounds eq. 1 differently (fused multiply-adds;
``tests/test_replay.py``), so the numbers agree to rounding, not to the bit:

* the replays held on the orbit, and the replay about the neutral posture at
  0 kg, stay near a stable cycle: measured 1e-12 relative; pinned at 1e-8
  (the optimum itself is IPOPT's, converged to ``tol = 1e-8``);
* the replay about the neutral posture at 0.5 kg falls off the orbit and the
  arm spins (its status says so): a chaotic run that amplifies the last
  bits, measured 1.3e-7 relative after 10 cycles; pinned at 1e-5. The last bits
  of the optimum depend on the machine (IPOPT's linear algebra): on another
  2-core machine the 0.5 kg solve took 62 iterations instead of 64, its energy
  moved by 5e-13 relative and this run's energy by 2.5e-6 (1718.1019 J against
  1718.1063 J), across a rounding edge of the printed figure. What stays fixed
  is pinned: its status, and an energy over fifty times the orbit replay's (87 here).

Every other figure the table prints (``Table2.to_text``) must read the same.
"""

import math

import numpy as np
import pytest

pytest.importorskip("casadi")

from tacitarm.experiments.table2 import evaluate_solution, table2
from tacitarm.metrics.cycles import cycle_metrics
from tacitarm.optimal.periodic import solve_periodic
from tacitarm.paper import paper_arm, paper_task
from tacitarm.reporting import to_text

#: ``reproduce table2 --format json`` with the replays on the Python loop (solve times left out).
BEFORE = [
    {"load_kg": 0.0, "error_rms_m": 0.0003850448060157971, "energy_j": 12.161722546797758,
     "optimum_energy_j": 12.146209833340475, "paper_error_rms_m": 0.019,
     "paper_energy_j": 16.51, "tacit_energy_j": 14.085645401077329,
     "tacit_error_rms_m": 0.021749610560119485,
     "neutral_feedback_error_rms_m": 0.01825204332334873,
     "neutral_feedback_energy_j": 18.163474961485715, "replay_status": "ok",
     "neutral_feedback_status": "ok", "iterations": 30, "warm_started": False},
    {"load_kg": 0.5, "error_rms_m": 0.0015520735902192944, "energy_j": 19.83660949716235,
     "optimum_energy_j": 19.77236508362619, "paper_error_rms_m": 0.019,
     "paper_energy_j": 22.65, "tacit_energy_j": 25.730929207677924,
     "tacit_error_rms_m": 0.04395647352671986,
     "neutral_feedback_error_rms_m": 0.7824654670046367,
     "neutral_feedback_energy_j": 1718.1062597262949, "replay_status": "ok",
     "neutral_feedback_status": "spinning,strayed,unsettled", "iterations": 64,
     "warm_started": True},
]  # fmt: skip

#: How each figure is printed in ``Table2.to_text``.
PRINTED = {
    "error_rms_m": "{:.4f}",
    "energy_j": "{:.2f}",
    "optimum_energy_j": "{:.2f}",
    "tacit_energy_j": "{:.2f}",
    "neutral_feedback_error_rms_m": "{:.4f}",
    "neutral_feedback_energy_j": "{:.2f}",
}

#: The chaotic run (see the module docstring).
SPINNING = {(0.5, "neutral_feedback_error_rms_m"), (0.5, "neutral_feedback_energy_j")}


@pytest.fixture(scope="module")
def tab():
    return table2()


@pytest.mark.slow
def test_table2_reads_as_before(tab):
    assert len(tab.rows) == len(BEFORE)
    for row, old in zip(tab.rows, BEFORE, strict=True):
        load = old["load_kg"]
        for key, value in old.items():
            if key == "iterations":
                continue  # the solver's count, not a figure of the table's claim
            if isinstance(value, float) and key != "load_kg":
                rtol = 1e-5 if (load, key) in SPINNING else 1e-8
                assert math.isclose(row[key], value, rel_tol=rtol), (load, key, row[key], value)
            else:
                assert row[key] == value, (load, key)
        for key, fmt in PRINTED.items():
            if (load, key) not in SPINNING:
                assert fmt.format(row[key]) == fmt.format(old[key]), (load, key)
    spinning = tab.rows[1]
    assert spinning["neutral_feedback_status"] == "spinning,strayed,unsettled"
    assert spinning["neutral_feedback_energy_j"] > 50 * spinning["energy_j"]
    assert "[s]" in to_text(tab)


@pytest.mark.slow
def test_replay_of_the_optimum_is_the_same_on_both_loops():
    """The 0.5 kg optimum replayed 10 cycles about its orbit, compiled and in plain Python."""
    sol = solve_periodic(paper_arm(0.5), paper_task())
    fast = evaluate_solution(sol, cycles=10)
    slow = evaluate_solution(sol, cycles=10, compiled=False)
    assert fast.settings["path"] == "compiled" and slow.settings["path"] == "python"
    np.testing.assert_array_equal(fast.tau_ff, slow.tau_ff)
    np.testing.assert_allclose(fast.q, slow.q, rtol=0, atol=1e-10)
    mf, ms = cycle_metrics(fast), cycle_metrics(slow)
    np.testing.assert_allclose(mf.energy, ms.energy, rtol=1e-10)
    np.testing.assert_allclose(mf.error_rms, ms.error_rms, rtol=1e-9)
