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
