"""Floquet multipliers of the closed loop's periodic orbit (arm, controller and learned integral).

The closed loop of a task-space controller on the arm, driven by a periodic
target of period ``T`` (2 s for the paper's 0.5 Hz line), is a periodic
system. Its *return map* (Poincaré map at a fixed target phase) takes the
full state at ``t = m T`` to the state one period later::

    P : x = (q, qd, I) -> x(T),   q [rad], qd [rad/s], I = integral of tau_fb [N m s]

(``I`` only for tacit learning, whose feedforward ``C I`` feeds it back;
feedback control integrates ``tau_fb`` without using it, which would add a
neutral direction with multiplier exactly 1, so it is left out there). Each
evaluation starts a run at ``t = 0`` with ``q0``, ``qd0`` and the
controller's integral set (:meth:`tacitarm.Session.set_state`): the target phase
is that of every multiple of the period, so ``P`` is the stroboscopic map of
the continuous run.

A *periodic orbit* is a fixed point ``x* = P(x*)``. For the integral this
needs ``integral_0^T tau_fb dt = 0``: the feedback averages to zero over a
cycle and the learned feedforward ``C I`` has taken over the cycle's mean
torque, which is what convergence of tacit learning means. Otherwise ``I``
drifts by the cycle mean of ``tau_fb`` each period and no orbit exists.
The orbit is found by running to convergence (``warmup``) and then by
Newton shooting on ``P(x) - x = 0``; :attr:`FloquetResult.closure` says how
well it closed.

The *Floquet multipliers* are the eigenvalues of the monodromy matrix
``DP(x*)``, computed by central finite differences: component ``i`` is
perturbed by ``h * s_i`` with the scale ``s_i = 1 + |x*_i|``. The orbit is
asymptotically stable when the spectral radius is below 1. The derivative
is computed for two steps, ``h`` and ``h_check``
(:data:`DEFAULT_H`, :data:`DEFAULT_H_CHECK`), and their agreement is
reported (:attr:`FloquetResult.h_agreement`): central differences err by
``O(h^2)``, rounding by ``O(eps / h)``, so the two agree to about 1e-6 on a
smooth orbit; a large disagreement marks an orbit too sensitive (chaotic)
for the linearisation to mean much.

Every return-map evaluation of every system runs as a lane of one
:class:`tacitarm.Session` (one per kind of loop), advanced by whole
periods, so many gain settings cost little more than one.
"""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from tacitarm import _validation as v
from tacitarm.analysis._loop_system import LoopSystem
from tacitarm.arm.model import ArmParams
from tacitarm.controllers.feedback import (
    TaskSpaceGains,
)
from tacitarm.paper import PAPER_DURATION, START_POSTURE
from tacitarm.simulation.run import Run
from tacitarm.simulation.session import Session
from tacitarm.simulation.stability import check_step_stability
from tacitarm.tasks.base import Task

__all__ = [
    "CLOSURE_TOL",
    "DEFAULT_H",
    "DEFAULT_H_CHECK",
    "FloquetResult",
    "LoopSystem",
    "arm_floquet",
    "floquet_batch",
    "monodromy",
    "multipliers_of",
    "return_map",
]

log = logging.getLogger(__name__)

#: Relative state perturbation of the central differences [-].
DEFAULT_H = 1e-6
#: The second perturbation of the convergence check [-].
DEFAULT_H_CHECK = 1e-5
#: Scaled closure ``max_i |P(x)_i - x_i| / s_i`` below which Newton shooting stops [-].
CLOSURE_TOL = 1e-9
#: Fractions of the Newton step tried by the line search.
_ALPHAS = (1.0, 0.5, 0.25, 0.125)


def return_map(
    systems: Sequence[LoopSystem],
    which: Sequence[int] | np.ndarray,
    states: np.ndarray,
    *,
    periods: int = 1,
    threads: int | None = None,
) -> np.ndarray:
    """Apply the return map ``periods`` times to many states of many systems in one batch.

    Parameters
    ----------
    systems : sequence of LoopSystem
        The loops (all with the same joint count and state size).
    which : sequence of int, shape (m,)
        For each state, the index of its system.
    states : ndarray, shape (m, n_state)
        Start states ``(q [rad], qd [rad/s], I [N m s])`` at target phase 0.
    periods : int
        How many periods to run (1: the map ``P``).
    threads : int, optional
        numba threads (default: all).

    Returns
    -------
    ndarray, shape (m, n_state)
        The states after ``periods`` periods; NaN rows for runs that diverged.
    """

    which = np.asarray(which, dtype=np.int64)
    states = np.asarray(states, dtype=float)
    if states.ndim != 2 or states.shape[0] != which.shape[0]:
        raise v.ParameterError(
            f"states must have shape (m, n_state) with m = len(which) = {which.shape[0]}, "
            f"got {states.shape}"
        )
    periods = v.integer("periods", periods, minimum=1)
    if which.ndim != 1 or np.any(which < 0) or np.any(which >= len(systems)):
        raise v.ParameterError(
            f"which must index the {len(systems)} systems (0 to {len(systems) - 1}), "
            f"got {which.tolist()!r:.80}"
        )
    runs: list[Run] = []
    checked: set[int] = set()
    for i, x in zip(which, states, strict=True):
        sysm = systems[int(i)]
        n = sysm.n
        if x.shape[0] != sysm.n_state:
            raise v.ParameterError(
                f"states of system {int(i)} must have {sysm.n_state} components, got {x.shape[0]}"
            )
        ctrl = sysm.controller()
        runs.append(
            Run(
                sysm.arm,
                ctrl,
                sysm.task,
                x[:n],
                periods * sysm.period,
                qd0=x[n : 2 * n],
                dt=sysm.dt,
                integrator=sysm.integrator,
                max_speed=sysm.max_speed,
            )
        )
        if int(i) not in checked:
            # the step check once per loop (it samples postures; a 1e-6 perturbation of the
            # start does not change its verdict, and it is costly per run)
            check_step_stability(sysm.arm, ctrl, x[:n], sysm.dt, sysm.integrator)
            checked.add(int(i))
    # one session for every group of rows that can share a compiled loop
    groups: dict[tuple, list[int]] = {}
    for r, i in enumerate(which):
        sysm = systems[int(i)]
        key = (
            type(sysm.task),  # another kind of task has another kernel: another loop
            sysm.n,
            float(sysm.dt),
            sysm.integrator,
            sysm.period,
            float(sysm.max_speed),
        )
        groups.setdefault(key, []).append(r)
    res = np.full_like(states, np.nan)
    for rows in groups.values():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            session = Session([runs[r] for r in rows], threads=threads)
        learning = [systems[int(which[r])].learning for r in rows]
        if any(learning):
            state = session.state()
            integral = state["controller.integral_"]
            for lane, r in enumerate(rows):
                if learning[lane]:
                    n = systems[int(which[r])].n
                    integral[lane] = states[r, 2 * n : 3 * n]
            session.set_state({"controller.integral_": integral})
        first = session.runs[0]
        session.advance(int(v.whole_steps(first.duration, first.dt)))
        out = session.state()
        for lane, r in enumerate(rows):
            if out["status"][lane, 0] != 0:
                continue
            n = systems[int(which[r])].n
            res[r, :n] = out["q"][lane]
            res[r, n : 2 * n] = out["qd"][lane]
            if learning[lane]:
                res[r, 2 * n : 3 * n] = out["controller.integral_"][lane]
    return res


def _scale(x: np.ndarray) -> np.ndarray:
    return 1.0 + np.abs(x)


def monodromy(
    fmap: Callable[[np.ndarray, np.ndarray], np.ndarray],
    x: np.ndarray,
    h: float | Sequence[float] = DEFAULT_H,
) -> tuple[np.ndarray, list[np.ndarray]]:
    """The map at ``x`` and its Jacobians by central differences, for each step in ``h``.

    Parameters
    ----------
    fmap : callable
        ``fmap(which, states) -> states'``: the map of many states of many
        systems at once (``which`` indexes the systems); :func:`return_map`
        with the systems bound, or any vectorised map for testing.
    x : ndarray, shape (S, d)
        One base state per system.
    h : float or sequence of float
        Relative perturbations [-]; component ``i`` moves by ``h (1 + |x_i|)``.

    Returns
    -------
    px : ndarray, shape (S, d)
        The map at ``x``.
    jacobians : list of ndarray, shape (S, d, d)
        ``DP`` per system, one array per step in ``h``.
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))
    hs = [float(h)] if np.isscalar(h) else [float(a) for a in h]
    S, d = x.shape
    s = _scale(x)
    blocks = [x]
    which = [np.arange(S)]
    for hv in hs:
        for sign in (1.0, -1.0):
            pert = np.repeat(x[:, None, :], d, axis=1)  # (S, d, d): row j perturbs comp j
            idx = np.arange(d)
            pert[:, idx, idx] += sign * hv * s
            blocks.append(pert.reshape(S * d, d))
            which.append(np.repeat(np.arange(S), d))
    allx = np.concatenate(blocks)
    allw = np.concatenate(which)
    ally = fmap(allw, allx)
    px = ally[:S]
    jacs = []
    off = S
    for hv in hs:
        plus = ally[off : off + S * d].reshape(S, d, d)
        off += S * d
        minus = ally[off : off + S * d].reshape(S, d, d)
        off += S * d
        # (plus - minus)[s, j, :] is the column j of DP times 2 h s_j
        jac = np.swapaxes((plus - minus) / (2.0 * hv * s[:, :, None]), 1, 2)
        jacs.append(jac)
    return px, jacs


def multipliers_of(jac: np.ndarray) -> np.ndarray:
    """Eigenvalues of ``jac`` sorted by decreasing modulus (NaN where ``jac`` is not finite)."""
    jac = np.asarray(jac, dtype=float)
    if not np.all(np.isfinite(jac)):
        return np.full(jac.shape[-1], np.nan + 0j)
    mu = np.linalg.eigvals(jac)
    return mu[np.argsort(-np.abs(mu), kind="stable")]


@dataclass(frozen=True)
class FloquetResult:
    """The Floquet analysis of one loop's periodic orbit.

    Attributes
    ----------
    multipliers : ndarray of complex, shape (d,)
        Eigenvalues of the monodromy matrix, by decreasing modulus.
    spectral_radius : float
        Largest modulus [-]; below 1: the orbit is asymptotically stable.
    closure : float
        ``max_i |P(x*)_i - x*_i| / (1 + |x*_i|)`` at the returned state [-].
    closure_warmup : float
        The same at the state the warm-up run ended in (how well the simulated run repeats).
    state : ndarray, shape (d,)
        ``x*``, the orbit's state at target phase 0: q [rad], qd [rad/s], I [N m s].
    monodromy : ndarray, shape (d, d)
        ``DP(x*)`` with step ``h``.
    h : tuple of float
        The two steps of the convergence check (``h``, ``h_check``).
    h_agreement : float
        ``max |DP_h - DP_hcheck| / max |DP_h|`` [-].
    radius_check : float
        The spectral radius with ``h_check`` [-].
    newton_iterations : int
        Shooting steps taken.
    closed : bool
        Whether the orbit closed to within the tolerance.
    labels : tuple of str
        Names of the state components.
    """

    multipliers: np.ndarray
    spectral_radius: float
    closure: float
    closure_warmup: float
    state: np.ndarray
    monodromy: np.ndarray
    h: tuple[float, float]
    h_agreement: float
    radius_check: float
    newton_iterations: int
    closed: bool
    labels: tuple[str, ...] = field(default_factory=tuple)

    def summary(self) -> str:
        """One line: radius, closure and the check."""
        return (
            f"spectral radius {self.spectral_radius:.6g} (h_check: {self.radius_check:.6g}, "
            f"monodromy agreement {self.h_agreement:.2g}); orbit "
            f"{'closed' if self.closed else 'did not close'} to {self.closure:.2g} after "
            f"{self.newton_iterations} Newton step(s) (warm-up end: {self.closure_warmup:.2g})"
        )


def _closure(px: np.ndarray, x: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore"):
        c = np.max(np.abs(px - x) / _scale(x), axis=1)
    return np.where(np.isfinite(c), c, np.inf)


def floquet_batch(
    systems: Sequence[LoopSystem],
    x0: np.ndarray,
    *,
    h: float = DEFAULT_H,
    h_check: float = DEFAULT_H_CHECK,
    newton: int = 10,
    tol: float = CLOSURE_TOL,
    max_step: float = 0.5,
    threads: int | None = None,
    fmap: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
) -> list[FloquetResult]:
    """Newton shooting from ``x0`` and the Floquet multipliers, for many loops at once.

    Parameters
    ----------
    systems : sequence of LoopSystem
        The loops (same joint count).
    x0 : ndarray, shape (S, d)
        A start state per loop at target phase 0 (for example the end of a
        run of whole periods).
    h, h_check : float
        Relative steps of the central differences and of their check [-].
    newton : int
        Most Newton steps on ``P(x) - x = 0`` (0: linearise at ``x0`` as it is).
    tol : float
        Scaled closure at which a loop stops iterating [-].
    max_step : float
        Largest scaled Newton step ``max_i |dx_i| / (1 + |x_i|)``; longer ones are shortened.
    threads : int, optional
        numba threads.
    fmap : callable, optional
        Replaces :func:`return_map` (``fmap(which, states)``), for testing.

    Returns
    -------
    list of FloquetResult
        One per loop. A loop whose Newton step fails or makes the closure
        worse keeps its best state; the result says how well it closed.
    """
    if fmap is None:
        if not systems:
            return []

        def fmap(which, states):
            return return_map(systems, which, states, threads=threads)

    x = np.atleast_2d(np.array(x0, dtype=float))
    S, d = x.shape
    h = v.real("h", h, positive=True)
    h_check = v.real("h_check", h_check, positive=True)
    newton = v.integer("newton", newton, minimum=0)
    active = np.ones(S, dtype=bool)
    iters = np.zeros(S, dtype=np.int64)
    px, (jac,) = monodromy(fmap, x, h)
    close = _closure(px, x)
    close0 = close.copy()
    for _ in range(newton):
        active &= close > tol
        if not active.any():
            break
        idx = np.flatnonzero(active)
        trial = x[idx].copy()
        for a, s_ in enumerate(idx):
            A = jac[s_] - np.eye(d)
            r = px[s_] - x[s_]
            try:
                dx = np.linalg.solve(A, -r) if np.all(np.isfinite(A)) else None
            except np.linalg.LinAlgError:
                dx = None
            if dx is None or not np.all(np.isfinite(dx)):
                active[s_] = False
                continue
            step = float(np.max(np.abs(dx) / _scale(x[s_])))
            if step > max_step:
                dx *= max_step / step
            trial[a] = x[s_] + dx
        idx2 = np.flatnonzero(active[idx])
        if idx2.size == 0:
            break
        sel = idx[idx2]
        # backtracking line search on the closure: P alone at x + a dx for each a
        base = x[sel]
        dxs = trial[idx2] - base
        cand = np.concatenate([base + a * dxs for a in _ALPHAS])
        cw = np.tile(np.arange(sel.size), len(_ALPHAS))
        cpx = _subset(fmap, sel)(cw, cand)
        cclose = _closure(cpx, cand).reshape(len(_ALPHAS), sel.size)
        best = np.argmin(cclose, axis=0)
        chosen = np.array([cand[b * sel.size + a] for a, b in enumerate(best)])
        improved = cclose[best, np.arange(sel.size)] < close[sel]
        iters[sel] += 1
        keep = sel[improved]
        active[sel[~improved]] = False
        if keep.size == 0:
            break
        tpx, (tjac,) = monodromy(_subset(fmap, keep), chosen[improved], h)
        x[keep], px[keep], jac[keep] = chosen[improved], tpx, tjac
        close[keep] = _closure(tpx, chosen[improved])
    _, (jac_c,) = monodromy(fmap, x, h_check)
    out = []
    labels_all = [s.state_labels() if isinstance(s, LoopSystem) else () for s in systems]
    for s_ in range(S):
        mu = multipliers_of(jac[s_])
        mu_c = multipliers_of(jac_c[s_])
        rho = float(np.abs(mu[0])) if np.isfinite(mu[0]) else math.nan
        rho_c = float(np.abs(mu_c[0])) if np.isfinite(mu_c[0]) else math.nan
        with np.errstate(invalid="ignore"):
            denom = float(np.nanmax(np.abs(jac[s_]))) if np.any(np.isfinite(jac[s_])) else 0.0
            agree = float(np.max(np.abs(jac[s_] - jac_c[s_]))) / denom if denom > 0 else math.nan
        out.append(
            FloquetResult(
                multipliers=mu,
                spectral_radius=rho,
                closure=float(close[s_]),
                closure_warmup=float(close0[s_]),
                state=x[s_].copy(),
                monodromy=jac[s_].copy(),
                h=(h, h_check),
                h_agreement=agree,
                radius_check=rho_c,
                newton_iterations=int(iters[s_]),
                closed=bool(close[s_] <= tol),
                labels=labels_all[s_] if s_ < len(labels_all) else (),
            )
        )
    return out


def _subset(fmap, sel: np.ndarray):
    def sub(which, states):
        return fmap(sel[np.asarray(which)], states)

    return sub


def warmup_states(
    systems: Sequence[LoopSystem],
    q0,
    duration: float,
    *,
    threads: int | None = None,
) -> np.ndarray:
    """The state of each loop after ``duration`` [s] (whole periods) from rest at ``q0`` [rad].

    The controller starts from a zero integral (``reset=True``), as in the paper's runs.
    Rows of runs that diverged are NaN.
    """
    periods = v.whole_steps(duration, systems[0].period)
    if periods is None:
        raise v.ParameterError(
            f"duration [s] must be a whole number of periods of {systems[0].period:g} s, "
            f"got {duration!r}"
        )
    d = systems[0].n_state
    n = systems[0].n
    x = np.zeros((len(systems), d))
    x[:, :n] = np.asarray(q0, dtype=float)
    return return_map(systems, np.arange(len(systems)), x, periods=periods, threads=threads)


def arm_floquet(
    arm: ArmParams,
    gains: TaskSpaceGains,
    task: Task,
    q0=None,
    *,
    learning: bool = True,
    warmup: float = PAPER_DURATION,
    dt: float = 1e-3,
    integrator: str = "semi_implicit_euler",
    h: float = DEFAULT_H,
    h_check: float = DEFAULT_H_CHECK,
    newton: int = 10,
    tol: float = CLOSURE_TOL,
    threads: int | None = None,
) -> FloquetResult:
    """The Floquet multipliers of one loop: run ``warmup`` [s] from ``q0``, then shoot.

    Parameters
    ----------
    arm, gains, task, learning, dt, integrator
        The loop (see :class:`LoopSystem`).
    q0 : sequence of float, optional
        Start posture [rad] of the warm-up run (default: the paper's, 0, 90, 0 degrees).
    warmup : float
        Length of the warm-up run [s], whole periods (the paper's runs: 70 s).
    h, h_check, newton, tol, threads
        See :func:`floquet_batch`.

    Returns
    -------
    FloquetResult
    """

    sysm = LoopSystem(arm, gains, task, learning, dt, integrator)
    x0 = warmup_states([sysm], START_POSTURE if q0 is None else q0, warmup, threads=threads)
    res = floquet_batch([sysm], x0, h=h, h_check=h_check, newton=newton, tol=tol, threads=threads)[
        0
    ]
    log.info("Floquet analysis: %s", res.summary())
    return res
