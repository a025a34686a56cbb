"""Experiments and sweeps at scale: experiment files, a resumable store, Dask.

Experiment files (TOML) are read by :func:`load_experiment` (their layout:
:mod:`tacitarm.spec`); :func:`run_sweep` runs one into a
resumable store (locally, on a Dask ``LocalCluster`` or on a cluster),
:func:`load` reads the store's tables and :func:`status` says how far it got.
"""

from tacitarm.spec import (
    Experiment,
    build_run,
    load_experiment,
    resolve_run,
)
from tacitarm.sweeps.runner import run_sweep
from tacitarm.sweeps.store import DamagedStoreError, StoreError, load, status

__all__ = [
    "DamagedStoreError",
    "Experiment",
    "StoreError",
    "build_run",
    "load",
    "load_experiment",
    "resolve_run",
    "run_sweep",
    "status",
]
