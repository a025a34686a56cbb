"""Experiments and sweeps at scale: the resumable store, Dask, run classes and the atlas."""

from tacitarm.sweeps.runner import run_sweep
from tacitarm.sweeps.store import load, status

__all__ = ["load", "run_sweep", "status"]
