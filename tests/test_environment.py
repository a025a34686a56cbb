"""The machine is not a result: options the machine cannot meet stop a sweep before any work.

An audit found ``--threads 1000`` stored every run of a sweep as ``invalid``
("threads must be at most 2 on this machine") and a later run without the
option resumed them as done. The machine's limits are a :class:`MachineError`:
checked before anything is written, and re-raised, never stored, where only a
worker can see them.
"""

from __future__ import annotations

import os

import numba
import pytest

from tacitarm import MachineError, ParameterError
from tacitarm.spec import build_run
from tacitarm.sweeps import run_sweep, runner
from test_store import small_experiment


def test_too_many_threads_stop_a_sweep_before_any_work(tmp_path):
    out = tmp_path / "o1"
    too_many = numba.config.NUMBA_NUM_THREADS + 1
    with pytest.raises(MachineError, match=rf"threads must be at most .* got {too_many}"):
        run_sweep(small_experiment(duration_s=2.0), out, threads=too_many, progress=False)
    assert not out.exists()  # nothing written, nothing to resume as done
    with pytest.raises(MachineError, match="times workers"):
        run_sweep(
            small_experiment(duration_s=2.0),
            out,
            threads=4 * (os.cpu_count() or 1),
            workers=2,
            progress=False,
        )
    assert not out.exists()


def test_a_machine_error_inside_a_chunk_is_raised_not_stored():
    exp = small_experiment(duration_s=2.0)
    specs = exp.specs()[:2]
    with pytest.raises(MachineError, match="on this machine"):
        runner.compute_chunk(
            0, [0, 1], specs, build_run, threads=numba.config.NUMBA_NUM_THREADS + 1
        )


def test_a_machine_error_is_a_parameter_error_for_callers_that_catch_those():
    assert issubclass(MachineError, ParameterError)


def test_a_record_larger_than_the_machine_is_refused_before_work(monkeypatch):
    import tacitarm
    from tacitarm.simulation import batch
    from tacitarm.simulation import run as run_module

    monkeypatch.setattr(run_module, "physical_memory", lambda: 2**30)  # a 1 GiB machine
    spec = tacitarm.RunSpec(duration_s=4000.0, record="full")  # 4e6 rows: about 1.2 GiB
    with pytest.raises(
        MachineError, match=r"duration \[s\] = 4000.0 .* record 'full' needs about"
    ):
        tacitarm.simulate(spec)
    with pytest.raises(MachineError, match="record='cycles' keeps only the per-cycle metrics"):
        tacitarm.simulate_batch([spec], record="full")
    # the per-cycle record of the same run is small: it passes the check
    batch.check_memory([batch.prepare(0, spec.to_run(), compiled=None, reset=True)], "cycles", 1)


def test_a_run_longer_than_the_documented_limit_is_refused():
    import tacitarm
    from tacitarm.simulation.batch import MAX_STEPS

    run = tacitarm.RunSpec(duration_s=4.0).to_run()
    long = tacitarm.Run(run.arm, run.controller, run.task, run.q0, duration=1e9)
    with pytest.raises(ParameterError, match=r"1e\+12 steps, more than the 1e\+10"):
        tacitarm.simulate_batch([long])
    with pytest.raises(ParameterError, match=r"run\.dt_s: a run is at most 1e\+10 steps"):
        tacitarm.RunSpec(duration_s=1e9)
    assert MAX_STEPS == 10**10


def test_too_many_steps_name_both_the_duration_and_the_step():
    import tacitarm

    with pytest.raises(ParameterError, match=r"duration_s and run\.dt_s.*70\.0 s / 1e-09 s"):
        tacitarm.RunSpec(duration_s=70.0, dt_s=1e-9)
