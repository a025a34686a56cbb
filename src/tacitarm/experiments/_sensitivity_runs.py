"""The sensitivity study's parameters, arms, cells and runs: what it varies and measures."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tacitarm import _validation as v
from tacitarm._validation import ParameterError
from tacitarm.arm.anthropometry import DE_LEVA
from tacitarm.arm.model import ArmParams
from tacitarm.metrics.health import CONVERGED_TOLERANCE
from tacitarm.paper import (
    CONTROLLER_NAMES,
    PAPER_DURATION,
    PAPER_INERTIAS,
    PAPER_LENGTHS,
    PAPER_LOADS,
    PAPER_MASS_SCALE,
    PAPER_MASSES,
)
from tacitarm.paper import published as paper
from tacitarm.simulation.batch import Run, simulate_batch
from tacitarm.spec import RunSpec, build_arm

METHODS = ("sobol", "morris")
#: Default base samples (Sobol: a power of 2) or trajectories (Morris) per method.
DEFAULT_SAMPLES = {"sobol": 256, "morris": 64}
#: Morris grid levels.
MORRIS_LEVELS = 4
#: Tolerances of the criterion: error cells 5 %, energy cells 10 %.
TOLERANCES = {"error_rms_m": 0.05, "energy_j": 0.10}
QUANTITIES = ("error_rms_m", "energy_j", "energy_ff_j", "energy_fb_j")
#: Largest relative change from the cycle before at the last cycle of a settled run
#: (:data:`tacitarm.metrics.health.CONVERGED_TOLERANCE`, the one definition).
SETTLE_TOL = CONVERGED_TOLERANCE
#: Largest load radius [m] (a sphere at the tip).
LOAD_RADIUS_MAX = 0.05
#: Solid sphere: I = 0.4 m r^2.
SPHERE_FACTOR = 0.4

_SEGMENTS = ("upper_arm", "forearm", "hand")
_JOINTS = ("shoulder", "elbow", "wrist")
#: Settings simulated per batch (chunk) of runs.
CHUNK_SAMPLES = 128


@dataclass(frozen=True)
class Parameter:
    """One unstated parameter and its plausible range.

    Attributes
    ----------
    name : str
        Key in a setting (``"com_forearm"``, ``"damping"``, ...).
    low, high : float
        Range sampled uniformly, in ``unit``.
    nominal : float
        The value of our Table 1 (De Leva's ratio, 1, or 0).
    unit : str
        Unit, as printed (``"-"``, ``"m"``, ``"N m s/rad"``, ``"kg m^2"``).
    description : str
        What it is.
    """

    name: str
    low: float
    high: float
    nominal: float
    unit: str
    description: str


def parameter_space(per_joint: bool = False) -> tuple[Parameter, ...]:
    """The parameters and ranges of the analysis (see the module's notes).

    Parameters
    ----------
    per_joint : bool
        One damping and one armature per joint (``damping_shoulder``, ...)
        instead of one value shared by every joint.
    """
    out = []
    for seg in _SEGMENTS:
        r = DE_LEVA["male"][seg].com_ratio
        out.append(
            Parameter(
                f"com_{seg}",
                0.8 * r,
                1.2 * r,
                r,
                "-",
                f"{seg} centre of mass over length (De Leva {r:g}, +-20 %)",
            )
        )
    out.append(Parameter("inertia_scale", 0.8, 1.2, 1.0, "-", "factor on every inertia"))
    out.append(
        Parameter(
            "load_radius",
            0.0,
            LOAD_RADIUS_MAX,
            0.0,
            "m",
            "hand load as a sphere of this radius at the tip (0: point load)",
        )
    )
    joints = [f"_{j}" for j in _JOINTS] if per_joint else [""]
    for suffix in joints:
        where = f" of the {suffix[1:]}" if suffix else " of every joint"
        out.append(
            Parameter(f"damping{suffix}", 0.0, 0.05, 0.0, "N m s/rad", f"viscous damping{where}")
        )
    for suffix in joints:
        where = f" of the {suffix[1:]}" if suffix else " of every joint"
        out.append(
            Parameter(
                f"armature{suffix}", 0.0, 1e-3, 0.0, "kg m^2", f"armature{where}, before x0.3"
            )
        )
    return tuple(out)


def nominal_values(per_joint: bool = False) -> dict[str, float]:
    """The setting of our Table 1: De Leva's centres of mass, inertia as stated, nothing else."""
    return {p.name: p.nominal for p in parameter_space(per_joint)}


def _check_values(values: Mapping[str, float], space: Sequence[Parameter]) -> dict[str, float]:
    if not isinstance(values, Mapping):
        raise ParameterError(f"values must be a mapping of parameter names, got {values!r}")
    names = [p.name for p in space]
    unknown = sorted(set(values) - set(names))
    missing = [n for n in names if n not in values]
    if unknown or missing:
        raise ParameterError(
            f"values must hold exactly the parameters {names}; "
            f"unknown {unknown}, missing {missing}"
        )
    return {n: v.real(f"values[{n!r}]", values[n]) for n in names}


def arm_table(values: Mapping[str, float], load_kg: float = 0.0) -> dict[str, Any]:
    """The arm keys of a ``[run]`` table (:mod:`tacitarm.spec`) for one setting.

    Parameters
    ----------
    values : mapping
        One value per parameter of :func:`parameter_space` (shared or per
        joint, told apart by the keys), in the parameters' units.
    load_kg : float
        Hand load as the paper states it [kg]; scaled by 0.3 like the arm.

    Returns
    -------
    dict
        A ``"custom"`` arm: the paper's segments with the setting's centres of
        mass [m] and inertias [kg m^2], ``mass_scale`` 0.3, the load, and the
        joints' ``damping`` [N m s/rad] and ``armature`` [kg m^2] and the load's
        inertia [kg m^2] (a sphere of radius ``load_radius``), before scaling.
    """
    per_joint = "damping_shoulder" in values if isinstance(values, Mapping) else False
    vals = _check_values(values, parameter_space(per_joint))
    load = v.real("load_kg [kg]", load_kg, nonnegative=True)
    segments = [
        {
            "length_m": length,
            "mass_kg": mass,
            "com_m": vals[f"com_{name}"] * length,
            "inertia_kg_m2": inertia * vals["inertia_scale"],
            "name": name,
        }
        for name, length, mass, inertia in zip(
            _SEGMENTS, PAPER_LENGTHS, PAPER_MASSES, PAPER_INERTIAS, strict=True
        )
    ]
    if per_joint:
        damping = [vals[f"damping_{j}"] for j in _JOINTS]
        armature = [vals[f"armature_{j}"] for j in _JOINTS]
    else:
        damping, armature = [vals["damping"]] * 3, [vals["armature"]] * 3
    radius = vals["load_radius"]
    return {
        "arm": "custom",
        "segments": segments,
        "joint_names": list(_JOINTS),
        "mass_scale": PAPER_MASS_SCALE,
        "load_kg": load,
        "damping": damping,
        "armature": armature,
        "load_inertia_kg_m2": SPHERE_FACTOR * load * radius * radius,
    }


def arm_for(values: Mapping[str, float], load_kg: float = 0.0) -> ArmParams:
    """The paper's arm with ``values`` for its unstated parameters, 30 % scaled.

    Built from :func:`arm_table` (its parameters: ``values`` in the
    parameters' units, ``load_kg`` [kg]) by the run description's own arm
    builder (:func:`tacitarm.spec.build_arm`), so a setting is a run table like
    any other.

    Returns
    -------
    ArmParams
        With ``values`` equal to :func:`nominal_values`, exactly
        ``paper_arm(load_kg)``.
    """
    return build_arm(arm_table(values, load_kg), "setting")


def spec_for(
    values: Mapping[str, float],
    load_kg: float = 0.0,
    controller: str = "tacit",
    duration: float = PAPER_DURATION,
) -> RunSpec:
    """One run of the study as a run description (to run, save as TOML or sweep alone).

    Parameters
    ----------
    values : mapping
        One value per parameter of :func:`parameter_space`.
    load_kg : float
        Hand load as the paper states it [kg].
    controller : str
        One of the paper's controllers (``"pd"``, ``"tacit"``, ``"high_gain_pd"``).
    duration : float
        Length of the run [s].

    Returns
    -------
    RunSpec
        The run the study simulates for this setting, load and controller: the
        same arm, gains, line and start, so the same bits (a test).
    """
    return RunSpec(
        arm_table(values, load_kg), controller=controller, duration_s=duration, record="cycles"
    )


@dataclass(frozen=True)
class Cell:
    """One cell of Table 1.

    Attributes
    ----------
    load_kg : float
        Hand load as stated [kg].
    time_s : float
        End of the cycle [s].
    controller : str
    quantity : str
        ``"error_rms_m"`` [m], ``"energy_j"``, ``"energy_ff_j"`` or ``"energy_fb_j"`` [J].
    paper : float
        The paper's value.
    tolerance : float or None
        Largest relative deviation allowed by the criterion; None for cells
        outside it (FF and FB).
    """

    load_kg: float
    time_s: float
    controller: str
    quantity: str
    paper: float
    tolerance: float | None

    @property
    def key(self) -> str:
        """A short name, e.g. ``"tacit 0.5kg 70s energy_j"``."""
        return f"{self.controller} {self.load_kg:g}kg {self.time_s:g}s {self.quantity}"


def cells_for(times: Sequence[float] = (PAPER_DURATION,)) -> tuple[Cell, ...]:
    """The cells analysed at ``times`` [s] (each one of the paper's Table 1 times)."""
    out = []
    for t in _check_times(times):
        for load in PAPER_LOADS:
            for ctrl in CONTROLLER_NAMES:
                ref = paper.TABLE1[load][t][ctrl]
                if ctrl == "tacit":
                    vals = {q: ref[i][0] for i, q in enumerate(QUANTITIES)}
                else:
                    vals = {"error_rms_m": ref[0], "energy_j": ref[1]}
                for q in QUANTITIES:
                    if q in vals:
                        out.append(Cell(load, t, ctrl, q, float(vals[q]), TOLERANCES.get(q)))
    return tuple(out)


def _check_times(times: Sequence[float]) -> tuple[float, ...]:
    if isinstance(times, (int, float)) or not isinstance(times, Sequence) or not times:
        raise ParameterError(
            f"times must be a non-empty sequence of Table 1 times {paper.TABLE1_TIMES} [s], "
            f"got {times!r}"
        )
    out = []
    for i, t in enumerate(times):
        t = v.real(f"times[{i}] [s]", t)
        if t not in paper.TABLE1_TIMES:
            raise ParameterError(
                f"times[{i}] [s] must be one of Table 1's times {paper.TABLE1_TIMES}, got {t!r}"
            )
        if t not in out:
            out.append(t)
    return tuple(sorted(out))


def _runs_of(X: np.ndarray, space, duration: float) -> list[Run]:
    """Six runs per setting: (load, controller) in PAPER_LOADS x CONTROLLER_NAMES order.

    Each is the run of :func:`spec_for` (built once per load and controller, at
    the nominal setting) with the setting's arm, which the same arm builder
    makes from :func:`arm_table`: the bits of ``spec_for(values, load,
    controller)`` (a test), without checking a whole run table per run.
    """
    names = [p.name for p in space]
    per_joint = any(name.startswith("damping_") for name in names)
    nominal = nominal_values(per_joint)
    template = {
        (load, ctrl): spec_for(nominal, load, ctrl, duration)
        for load in PAPER_LOADS
        for ctrl in CONTROLLER_NAMES
    }
    runs = []
    for row in X:
        values = dict(zip(names, (float(x) for x in row), strict=True))
        for load in PAPER_LOADS:
            arm = arm_for(values, load)
            for ctrl in CONTROLLER_NAMES:
                runs.append(dataclasses.replace(template[(load, ctrl)].to_run(), arm=arm))
    return runs


def evaluate(
    X: np.ndarray,
    *,
    per_joint: bool = False,
    times: Sequence[float] = (PAPER_DURATION,),
    duration: float = PAPER_DURATION,
    settle_tol: float | None = SETTLE_TOL,
    threads: int | None = None,
    progress: Callable[[str], None] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Run Table 1 at every setting of ``X`` and read its cells.

    Parameters
    ----------
    X : ndarray, shape (S, D)
        Settings, one row per sample, columns in :func:`parameter_space` order.
    per_joint : bool
        Which parameter space the columns are.
    times : sequence of float
        Table 1 times [s] of the cells, each <= ``duration``.
    duration : float
        Length of every run [s] (the paper: 70).
    settle_tol : float or None
        Flag a run ``unsettled`` whose last cycle's error or energy differs
        from the cycle before by more than this fraction; None: never.
    threads : int, optional
        numba threads.
    progress : callable, optional
        Called with a short message before each chunk of runs.

    Returns
    -------
    Y : ndarray, shape (S, C)
        Cell values in :func:`cells_for` order (NaN where a run diverged
        before the cell's time).
    flags : ndarray of str, shape (S, 6)
        Per setting and run (loads x controllers): ``"ok"``, ``"diverged"``
        or ``"unsettled"``.
    """

    space = parameter_space(per_joint)
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[1] != len(space):
        raise ParameterError(
            f"X must have shape (samples, {len(space)}) for the parameters "
            f"{[p.name for p in space]}, got {X.shape}"
        )
    cells = cells_for(times)
    duration = v.real("duration [s]", duration, positive=True)
    late = [c.time_s for c in cells if c.time_s > duration + 1e-9]
    if late:
        raise ParameterError(
            f"times [s] must be <= duration {duration:g} s, got {sorted(set(late))}"
        )
    if settle_tol is not None:
        settle_tol = v.real("settle_tol", settle_tol, positive=True)
    run_of = {
        (ld, c): k
        for k, (ld, c) in enumerate((ld, c) for ld in PAPER_LOADS for c in CONTROLLER_NAMES)
    }
    n_runs = len(run_of)
    S = X.shape[0]
    Y = np.full((S, len(cells)), np.nan)
    flags = np.full((S, n_runs), "ok", dtype=object)
    for a in range(0, S, CHUNK_SAMPLES):
        b = min(a + CHUNK_SAMPLES, S)
        if progress:
            progress(f"sensitivity: settings {a + 1}-{b} of {S} ({6 * (b - a)} runs)")
        batch = simulate_batch(_runs_of(X[a:b], space, duration), record="cycles", threads=threads)
        for s in range(a, b):
            for (load, ctrl), k in run_of.items():
                i = (s - a) * n_runs + k
                m = batch.segment_metrics(i)
                if batch.status[i]["status"] != "ok":
                    flags[s, k] = "diverged"
                elif settle_tol is not None and len(m) >= 2:
                    e, E = m.error_rms[-2:], m.energy[-2:]
                    change = max(
                        abs(e[1] - e[0]) / max(abs(e[1]), 1e-12),
                        abs(E[1] - E[0]) / max(abs(E[1]), 1e-12),
                    )
                    if not change <= settle_tol:
                        flags[s, k] = "unsettled"
                for j, c in enumerate(cells):
                    if (c.load_kg, c.controller) != (load, ctrl):
                        continue
                    if len(m) == 0 or m.t_end[-1] < c.time_s - 1e-9:
                        continue
                    Y[s, j] = float(getattr(m, _ATTR[c.quantity])[m.at(c.time_s)])
    return Y, flags


_ATTR = {
    "error_rms_m": "error_rms",
    "energy_j": "energy",
    "energy_ff_j": "energy_ff",
    "energy_fb_j": "energy_fb",
}
