"""Experiment files: one run, or a sweep of runs, described in TOML.

An experiment file has an optional top-level ``name``, an optional
``description``, an optional ``[plugins]`` table (``modules = ["mypkg.parts"]``:
modules imported first, that register the file's own controllers, tasks,
fields or engines), a ``[run]`` table and an optional ``[sweep]`` table. Every
key of ``[run]`` defaults to the paper's setting (Hayashibe & Shimoda 2014:
the 30 % arm, eq. 4's gains, eq. 3's line, the (0, 90, 0) degree start, 70 s
at 1 ms), so a file may give only what it changes::

    name = "gains"
    [run]
    controller = "tacit"        # pd | tacit | high_gain_pd | a registered one
    load_kg = 0.5
    duration_s = 70.0

    [run.gains]
    k = 20.0
    C = 0.15

    [run.task]
    kind = "line"
    tilt_deg = 0.0

    [sweep]                     # keys are dotted paths into [run]
    "gains.k" = [10.0, 20.0, 40.0]
    "gains.C" = { linspace = [0.05, 0.3, 6] }
    load_kg = [0.0, 0.5, 1.0]

The keys of ``[run]`` (units in the names or in brackets):

``arm``
    ``"paper"`` (default: section 2.4's segments, De Leva's centres of mass),
    ``"de_leva"`` (:func:`tacitarm.de_leva_arm` from ``body_mass_kg``, default
    70, and ``n_links``, default 3) or ``"custom"`` (the default when
    ``segments`` is given).
``segments``
    For ``arm = "custom"``: a list of at least two tables ``{length_m, mass_kg,
    com_m, inertia_kg_m2, name}`` (``name`` optional), shoulder first.
``com``
    ``"de_leva"`` (default) or ``"mid"``: centres of mass of the paper's and De
    Leva's arms.
``mass_scale``
    Factor on every mass, inertia and the load (paper arm: 0.3; others: 1).
``load_kg``
    Hand load as stated, before ``mass_scale`` [kg] (default 0).
``damping``
    Viscous friction of the joints [N m s/rad]: a number (every joint) or one
    per joint, >= 0 (default 0; not scaled by ``mass_scale``).
``armature``
    Rotor inertia of the joints, before ``mass_scale`` [kg m^2]: a number or
    one per joint, >= 0 (default 0).
``load_inertia_kg_m2``
    The hand load's own inertia about its centre, before ``mass_scale``
    [kg m^2] (default 0: a point load).
``joint_names``
    For ``arm = "custom"``: one name per joint, shoulder first (optional).
``controller``
    A registered controller (``tacitarm.controllers.CONTROLLERS``; default ``"tacit"``).
``gains``
    ``k`` [N/m], ``A`` [N m/rad], ``B`` [N m s/rad], ``C`` [1/s] (each a number,
    or ``A``/``B``/``C`` a list with one value per joint) and ``neutral_deg``
    (the neutral posture [deg]). Defaults: the controller's (eq. 4: k 20,
    A (0, 0, 0.05), B 0.01, C 0.15, neutral (0, 90, 0); high-gain PD: k 80).
``task``
    ``kind = "line"`` (default; eq. 3): ``p1``, ``p2`` [m], ``frequency_hz``,
    ``tilt_deg`` (counterclockwise about the midpoint), ``phase_deg``; or
    ``kind = "centre_out"``: ``centre`` [m], ``radius_m``, ``n_targets``,
    ``n_trials``, ``hold_s``, ``reach_s``, ``dwell_s``, ``back_s``, ``seed``.
``field``
    A force field on the hand: ``kind = "none"`` (default), ``kind = "curl"``
    with ``b`` [N s/m], or ``kind = "matrix"`` with ``B`` (2x2) [N s/m].
``q0_deg``, ``qd0_deg_s``
    Start posture [deg] (default (0, 90, 0)) and joint velocities [deg/s] (0).
``duration_s``, ``dt_s``
    Simulated time (default 70 s; a centre-out task: all its trials) and step
    (default 0.001 s); the step must divide the task's cycle (or trial) into
    whole steps and the duration must be whole steps and at least one cycle.
``integrator``, ``engine``, ``record``, ``max_speed``
    ``"semi_implicit_euler"`` | ``"rk4"``; ``"native"`` | ``"mujoco"`` |
    ``"ode"`` (or a plugin's); ``"cycles"`` (default) | ``"full"`` |
    ``"every:K"``; the speed [rad/s] above which a run stops as diverged
    (default 1000).
``engine_options``
    A table of the engine's options, checked by its registered schema
    (``"ode"``: ``stepper``, ``quick_iterations``, ``erp``, ``cfm``,
    ``inertia``, ``capsule_radius_m``; the other built-in engines take none);
    in the resolved table only where it differs from the engine's defaults.

Each key of ``[sweep]`` is a dotted path into ``[run]`` (``"gains.k"``,
``load_kg``, ``"task.tilt_deg"``, ``"engine_options.erp"``; an integer picks
a list item: ``"gains.C.2"``, ``"segments.0.mass_kg"``). Its value is a list of values or
one of ``{ linspace = [a, b, n] }`` (n values from a to b), ``{ geomspace =
[a, b, n] }`` (geometric, a and b > 0), ``{ logspace = [p, q, n] }`` (10^p to
10^q, as numpy's), ``{ range = [a, b, step] }`` (a, a + step, ... short of b,
as Python's) or ``{ values = [...] }``; generated values are rounded to 12
significant digits (so ``linspace = [0.05, 0.3, 6]`` holds exactly 0.15). The
keys combine as a grid (their Cartesian product, the last key varying
fastest). Random or Latin-hypercube samples come from a ``[sweep.sample]``
table::

    [sweep.sample]
    method = "lhs"              # or "random"
    n = 200
    seed = 1
    ranges = { "gains.k" = [5.0, 80.0], "gains.C" = [0.02, 0.6] }
    log = ["gains.k"]           # optional: uniform in log(value)

and combine with the grid keys as one more axis (every grid point takes every
sample). The runs are in grid order, samples innermost.

Every mistake raises :class:`~tacitarm.ParameterError` naming the key path
(``run.gains.C``, ``sweep."gains.k"[2]``), the value and what is allowed.
"""

from tacitarm.spec.cost import FIXED_OVERHEAD_S, RUN_OVERHEAD_S, STEP_COST_S, step_cost_factor
from tacitarm.spec.experiment import Experiment, load_experiment
from tacitarm.spec.run import (
    RUN_KEYS,
    build_arm,
    build_run,
    check_sweep,
    describe_spec,
    resolve_run,
    trust_resolved,
)
from tacitarm.spec.runspec import RunSpec
from tacitarm.spec.sweep import MAX_RUNS

__all__ = [
    "FIXED_OVERHEAD_S",
    "MAX_RUNS",
    "RUN_KEYS",
    "RUN_OVERHEAD_S",
    "STEP_COST_S",
    "Experiment",
    "RunSpec",
    "build_arm",
    "build_run",
    "check_sweep",
    "describe_spec",
    "load_experiment",
    "resolve_run",
    "step_cost_factor",
    "trust_resolved",
]
