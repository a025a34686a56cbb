"""Force-field adaptation (Shadmehr and Mussa-Ivaldi 1994) on centre-out reaching.

The protocol: baseline trials with no field, then trials in a velocity-
dependent curl field at the hand (``F = B v``, ``B = [[0, b], [-b, 0]]``)
with catch trials (field off) interspersed, then washout trials with the
field removed. Each trial of :class:`~tacitarm.CentreOutTask` is a hold at
the centre, a minimum-jerk reach of 0.1 m to one of 8 targets, a rest and
the way back. Measured per trial: the endpoint's RMS error against the
moving target, and the *path deviation*: the signed largest perpendicular
distance of the endpoint from the straight centre-target line during the
reach out (positive to the left of the direction of motion). Adaptation
shows as the deviation shrinking in the field, the after-effect as a
deviation of the opposite sign in the first washout trials and in catch
trials. At the paper's gains the arm's paths are far from straight even
without a field (it lags the 0.5 s reach and sags under gravity), so the
summary measures each trial's deviation against the mean baseline deviation
to the same target: what the field changed.

The controller learns across the whole run (one simulation, no reset
between trials).
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tacitarm import _validation as v
from tacitarm._report import Report
from tacitarm.engines.fields import ScheduledField
from tacitarm.experiments.forcefield_fel import make_fel_a
from tacitarm.metrics.cycles import cycle_metrics, segment_rows
from tacitarm.paper import START_POSTURE, make_controller, paper_arm
from tacitarm.result import SimulationResult
from tacitarm.simulation import simulate
from tacitarm.tasks.centre_out import CentreOutTask

__all__ = ["FORCEFIELD_CONTROLLERS", "ForceFieldResult", "forcefield", "path_deviation"]

log = logging.getLogger(__name__)


def _fel_a(load_kg: float, task: CentreOutTask, duration: float):

    return make_fel_a(load_kg, task, duration)


#: Controllers the experiment knows by name: ``factory(load_kg, task, duration)``.
#: ``"fel_a"`` is feedback-error learning with an inverse-kinematics plan of the whole
#: run and basis functions of the desired state
#: (:class:`tacitarm.controllers.fel_state.StateFELController`; the phase basis of
#: :class:`~tacitarm.controllers.fel.FELController` has no meaning on trials in a
#: random order). Building its plan takes tens of seconds in Python.
FORCEFIELD_CONTROLLERS: dict[str, Callable[[float, CentreOutTask, float], Any]] = {
    "pd": lambda load, task, duration: make_controller("pd"),
    "tacit": lambda load, task, duration: make_controller("tacit"),
    "fel_a": _fel_a,
}


def path_deviation(result: SimulationResult, task: CentreOutTask) -> np.ndarray:
    """Signed largest perpendicular deviation [m] of each trial's reach out, shape ``(K,)``.

    Over the reach out (from the end of the hold to the end of the rest at the
    target) of each whole trial, the endpoint's distance from the straight line
    from the centre to that trial's target, signed positive to the left of the
    direction of motion; the value of largest magnitude is returned.
    """

    bounds = segment_rows(result)
    offsets = task.offsets()
    dt = result.sample_dt
    lo = round(task.hold / dt)
    hi = round((task.hold + task.reach + task.dwell) / dt)
    out = np.empty(bounds.shape[0])
    centre = np.array(task.centre)
    for k, (a, _) in enumerate(bounds):
        d = offsets[k] / np.linalg.norm(offsets[k])
        rel = result.endpoint[a + lo : a + hi] - centre
        perp = d[0] * rel[:, 1] - d[1] * rel[:, 0]  # z of d x rel: left of the motion > 0
        out[k] = perp[np.argmax(np.abs(perp))]
    return out


@dataclass(frozen=True)
class ForceFieldResult(Report):
    """Per-trial learning curves of each controller.

    Attributes
    ----------
    phases : ndarray of str, shape (K,)
        ``"baseline"``, ``"field"``, ``"catch"`` or ``"washout"`` per trial.
    curves : dict
        Per controller: ``error_rms_m``, ``deviation_m`` (see
        :func:`path_deviation`) and ``field_effect_m`` (the deviation less the
        mean baseline deviation to the same target: what the field changed) per
        trial [m], and ``status`` (the run's health). The summary uses
        ``field_effect_m``.
    runs : dict of str to SimulationResult
        The simulations (for the hand-path figures).
    settings : dict
        The protocol.
    """

    phases: np.ndarray
    curves: dict[str, dict[str, Any]]
    runs: dict[str, SimulationResult]
    settings: dict[str, Any]

    def summary(self) -> dict[str, dict[str, float]]:
        """Per controller: mean ``|deviation|`` [m] early and late in the field, after-effect."""
        out = {}
        ph = self.phases
        field_idx = np.flatnonzero(ph == "field")
        wash_idx = np.flatnonzero(ph == "washout")
        base_idx = np.flatnonzero(ph == "baseline")
        catch_idx = np.flatnonzero(ph == "catch")
        k = max(1, min(8, field_idx.size // 4))
        for name, c in self.curves.items():
            dev = np.asarray(c["field_effect_m"])
            out[name] = {
                "baseline_abs_deviation_m": float(np.mean(np.abs(dev[base_idx[-k:]]))),
                "early_field_abs_deviation_m": float(np.mean(np.abs(dev[field_idx[:k]]))),
                "late_field_abs_deviation_m": float(np.mean(np.abs(dev[field_idx[-k:]]))),
                "early_field_mean_deviation_m": float(np.mean(dev[field_idx[:k]])),
                "late_catch_mean_deviation_m": float(np.mean(dev[catch_idx[-2:]]))
                if catch_idx.size
                else float("nan"),
                "after_effect_mean_deviation_m": float(np.mean(dev[wash_idx[:k]])),
                "late_washout_abs_deviation_m": float(np.mean(np.abs(dev[wash_idx[-k:]]))),
            }
        return out

    def document(self) -> dict[str, Any]:
        """Curves, phases and the summary (what :meth:`to_json` writes)."""
        return {
            "settings": self.settings,
            "phases": self.phases.tolist(),
            "curves": {
                n: {k: (list(map(float, x)) if k != "status" else x) for k, x in c.items()}
                for n, c in self.curves.items()
            },
            "summary": self.summary(),
        }


def forcefield(
    controllers: Sequence[str] = ("pd", "tacit", "fel_a"),
    *,
    load_kg: float = 0.0,
    b: float = 4.0,
    baseline: int = 16,
    learning: int = 64,
    washout: int = 16,
    catch_every: int = 8,
    seed: int = 0,
    engine: str = "native",
    progress: Callable[[str], None] | None = None,
) -> ForceFieldResult:
    """Run the force-field protocol for each controller.

    Parameters
    ----------
    controllers : sequence of str
        Names in :data:`FORCEFIELD_CONTROLLERS`.
    load_kg : float
        Hand load [kg] of the paper's arm (30 % masses; at 0.5 kg tacit
        learning spins the arm on centre-out reaching at the paper's gains).
    b : float
        Curl field strength [N s/m] (13 N s/m on the human arm in Shadmehr
        and Mussa-Ivaldi 1994; 4 N s/m is about proportionate at 30 % mass).
    baseline, learning, washout : int
        Trials in each phase, >= 1 each.
    catch_every : int
        Every this many field trials one is a catch trial (field off); 0 for none.
    seed : int
        Seed of the target order.
    engine : str
        The physics engine.
    progress : callable, optional
        Called with a short message before each run.
    """
    for name in controllers:
        v.choice("controllers", name, tuple(FORCEFIELD_CONTROLLERS))
    b = v.real("b [N s/m]", b)
    nb = v.integer("baseline", baseline, minimum=1)
    nl = v.integer("learning", learning, minimum=1)
    nw = v.integer("washout", washout, minimum=1)
    ce = v.integer("catch_every", catch_every, minimum=0)
    n_trials = nb + nl + nw
    task = CentreOutTask(n_trials=n_trials, seed=v.integer("seed", seed, minimum=0))
    phases = np.array(["baseline"] * nb + ["field"] * nl + ["washout"] * nw, dtype=object)
    gains = np.zeros(n_trials)
    gains[nb : nb + nl] = 1.0
    if ce:
        for i in range(nb, nb + nl):
            if (i - nb) % ce == ce - 1:
                gains[i] = 0.0
                phases[i] = "catch"
    field = ScheduledField(((0.0, b), (-b, 0.0)), tuple(gains), task.trial_duration)
    arm = paper_arm(v.real("load_kg [kg]", load_kg, nonnegative=True))
    curves, runs = {}, {}
    for name in controllers:
        if progress:
            progress(f"force field: {name}, {n_trials} trials")
        ctrl = FORCEFIELD_CONTROLLERS[name](load_kg, task, n_trials * task.trial_duration)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", v.TacitarmWarning)
            res = simulate(
                arm,
                ctrl,
                task,
                START_POSTURE,
                duration=n_trials * task.trial_duration,
                field=field,
                engine=engine,
                meta={"controller_name": name},
            )
        m = cycle_metrics(res)
        dev = path_deviation(res, task)
        order = task.order()
        base = np.array(
            [
                np.mean(dev[:nb][order[:nb] == k]) if np.any(order[:nb] == k) else 0.0
                for k in range(task.n_targets)
            ]
        )
        curves[name] = {
            "error_rms_m": m.error_rms,
            "deviation_m": dev,
            "field_effect_m": dev - base[order],
            "status": res.status,
        }
        runs[name] = res
        log.info("force field %s: %s", name, res.status)
    settings = {
        "load_kg": load_kg,
        "b": b,
        "baseline": nb,
        "learning": nl,
        "washout": nw,
        "catch_every": ce,
        "seed": seed,
        "engine": engine,
        "controllers": list(controllers),
        "trial_duration_s": task.trial_duration,
        "radius_m": task.radius,
    }
    return ForceFieldResult(np.array(phases.tolist()), curves, runs, settings)
