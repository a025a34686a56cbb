"""What a sweep costs before it runs: the measured step and run costs of ``--dry-run``."""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

from tacitarm.engines import ENGINES

log = logging.getLogger(__name__)

#: Wall time of one arm step of one run on one thread [s]: native engine,
#: semi-implicit Euler, per-cycle records, 3 joints, two runs in lock step, measured
#: on the development machine (2 cores, whose speed drifts by a fifth within the
#: hour): 67-91 ns a step and thread in ``simulate_batch`` of the gain and
#: load-by-direction atlases' runs, 76 ns fitted to whole sweeps (``tacitarm sweep``
#: of ``examples/gain_atlas.toml``, 2028 runs of 70 s: 6.0-8.7 s in ``run_sweep``).
STEP_COST_S = 76e-9
#: Time per run outside the simulation loop [s]: building it, its tables, its
#: classification and the store's chunk files and consolidation; 0.14-0.20 ms measured
#: there in chunks of 128 runs and 0.18-0.29 ms in chunks of 64
#: (``benchmarks/bench_sweep.py``), more for short runs and small sweeps.
RUN_OVERHEAD_S = 0.25e-3
#: Time per sweep besides [s]: the first batch of a process loads its compiled loop
#: from the cache and the first table imports pandas (through pyarrow), then the store
#: is opened and consolidated; 0.5-0.6 s for ``examples/table1.toml`` (6 runs) there.
FIXED_OVERHEAD_S = 0.5


def step_cost_factor(
    engine: str, integrator: str, options: Mapping[str, Any] | None = None
) -> float:
    """Cost of an arm step relative to :data:`STEP_COST_S` on ``engine`` with ``integrator``.

    Read from the engine's registration (meta ``costs``, measured where it is
    registered). An engine that states no cost for the integrator counts as
    the native Euler step (1.0), with one log message saying so. With
    ``options`` (a run's ``engine_options``), an engine's meta ``option_cost``,
    ``callable(options) -> factor``, scales it (ODE's quick stepper costs more
    than its world stepper).
    """
    part = ENGINES.get(engine, "run.engine")
    costs = part.meta.get("costs", {})
    if integrator not in costs:
        log.warning(
            "engine %r states no step cost for integrator %r; the estimate counts it as 1",
            engine,
            integrator,
        )
        return 1.0
    factor = float(costs[integrator])
    scale = part.meta.get("option_cost")
    if options and scale is not None:
        factor *= float(scale(options))
    return factor
