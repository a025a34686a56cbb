"""Experiments and sweeps at scale: experiment files, a resumable store, Dask.

Experiment files (TOML) are read by :func:`load_experiment` (their layout:
:mod:`tacitarm.sweeps.experiment`); :func:`run_sweep` runs one into a
resumable store (locally, on a Dask ``LocalCluster`` or on a cluster),
:func:`load` reads the store's tables and :func:`status` says how far it got.
"""

from tacitarm.sweeps.experiment import (
    ControllerKind,
    Experiment,
    build_run,
    controller_kinds,
    load_experiment,
    register_controller,
    resolve_run,
)
from tacitarm.sweeps.runner import run_sweep
from tacitarm.sweeps.store import load, status

__all__ = [
    "ControllerKind",
    "Experiment",
    "build_run",
    "controller_kinds",
    "load",
    "load_experiment",
    "register_controller",
    "resolve_run",
    "run_sweep",
    "status",
]
