"""The step check: is ``dt`` small enough for the stiffest mode of the closed loop?

A model-based check made by the simulation, which owns both the plant and the
controller (the controller never sees the model): see :func:`check_step_stability`.
"""

from __future__ import annotations

import functools
import math
import warnings

import numpy as np

from tacitarm import _validation as v
from tacitarm.arm import kinematics
from tacitarm.arm.model import ArmParams
from tacitarm.controllers.base import Controller
from tacitarm.controllers.feedback import TaskSpaceController
from tacitarm.model import mass_matrix

__all__ = ["CAUTION_MARGIN", "N_CHECK_POSTURES", "check_batch_stability", "check_step_stability"]


#: Largest ``dt * omega`` a step may take for the stiffest closed-loop mode.
#: Semi-implicit Euler on an undamped oscillator is stable for ``dt w < 2``;
#: the classical RK4 for ``dt w < 2 sqrt(2)``.
_STABILITY = {"semi_implicit_euler": 2.0, "rk4": 2.0 * math.sqrt(2.0)}


#: Postures the step check samples beside the start posture (seeded, reproducible).
N_CHECK_POSTURES = 64


#: Stability margin (1 = the linear limit) above which the step check warns.
CAUTION_MARGIN = 0.25


def _model_at(arm: ArmParams, qs: np.ndarray):
    """``L^-1`` (``M(q) = L L^T``) and ``J^T J`` at the postures ``qs`` (model side of the wall).

    The eigenvalues of ``M^-1 K`` are those of the symmetric ``L^-1 K L^-T``.
    """
    M = mass_matrix(arm, qs)
    J = kinematics.jacobian(arm.lengths, qs)
    return np.linalg.inv(np.linalg.cholesky(M)), np.swapaxes(J, 1, 2) @ J


@functools.lru_cache(maxsize=64)
def _sampled(arm: ArmParams):
    """The sampled postures of the step check and their model (seed 0, cached per arm)."""
    rng = np.random.default_rng(0)
    qs = rng.uniform(-math.pi, math.pi, (N_CHECK_POSTURES, arm.n_joints))
    return (qs, *_model_at(arm, qs))


@functools.lru_cache(maxsize=256)
def _postures_and_inverse_mass(arm: ArmParams, q0: tuple[float, ...]):
    """The checked postures (start first), their ``L^-1`` and ``J^T J``."""
    qs, Minv, JtJ = _sampled(arm)
    start = np.array(q0)[None]
    m0, j0 = _model_at(arm, start)
    return np.vstack([start, qs]), np.concatenate([m0, Minv]), np.concatenate([j0, JtJ])


def check_step_stability(
    arm: ArmParams, controller: Controller, q0, dt: float, integrator: str
) -> None:
    """Raise when ``dt`` [s] is too large for the stiffest mode of the closed loop.

    Only for the task-space controllers, whose gains are known: the
    linearised loop at a posture ``q`` has stiffness ``K = k J^T J + diag(A)``
    and damping ``diag(B)`` on the mass matrix ``M(q)``; its fastest rates
    are the largest eigenvalues of ``M^-1 K`` (as ``w^2``) and ``M^-1 D``.
    The check looks at the start posture and at
    :data:`N_CHECK_POSTURES` postures drawn uniformly over the joint space
    (seed 0), refuses a step unstable at any of them, and warns when the step
    is within a factor 2 of that limit (:data:`CAUTION_MARGIN`). A run whose
    trace bound (see :func:`_margin_bound`) is below that margin at every
    posture is cleared without computing eigenvalues. It neglects
    gravity, velocity terms and the slow learned integral, so a run that
    passes can still diverge (then :class:`SimulationDiverged` says when).
    This is a model-based check, done by the simulation loop, which owns
    both the plant and the controller.
    """
    if not isinstance(controller, TaskSpaceController):
        return
    g = controller.gains
    q0 = tuple(float(x) for x in q0)
    gains = (np.array([g.k]), np.array([g.A]), np.array([g.B]))
    # the bound is never below the exact margin: a run it clears needs no eigenvalues
    if _margin_bound(arm, q0, float(dt), integrator, *gains).max() < CAUTION_MARGIN:
        return
    margin, omega, rate, qs = _margins(arm, q0, float(dt), integrator, *gains)
    _judge(margin[0], omega[0], rate[0], qs, float(dt), integrator, warn=True)


def check_batch_stability(prepared) -> None:
    """The step check of :func:`check_step_stability` for many runs, vectorised.

    Runs that share the arm, the start posture, the step and the integrator are
    checked in one stacked eigenvalue computation. An unstable run raises a
    :class:`~tacitarm.ParameterError` naming its index; a batch does not warn
    near the limit (a sweep would repeat the warning for every run).
    """
    groups: dict[tuple, list] = {}
    for p in prepared:
        ctrl = p.run.controller
        if isinstance(ctrl, TaskSpaceController):
            key = (p.run.arm, tuple(float(x) for x in p.q0), float(p.run.dt), p.run.integrator)
            groups.setdefault(key, []).append(p)
    for (arm, q0, dt, integrator), members in groups.items():
        gains = [p.run.controller.gains for p in members]
        k = np.array([g.k for g in gains])
        A = np.array([g.A for g in gains])
        B = np.array([g.B for g in gains])
        # a run whose margin bound is below 1 at every posture is stable: no eigenvalues
        doubt = np.flatnonzero(_margin_bound(arm, q0, dt, integrator, k, A, B).max(axis=1) >= 1.0)
        if doubt.size == 0:
            continue
        margin, omega, rate, qs = _margins(arm, q0, dt, integrator, k[doubt], A[doubt], B[doubt])
        for j in np.flatnonzero(margin.max(axis=1) >= 1.0):
            try:
                _judge(margin[j], omega[j], rate[j], qs, dt, integrator, warn=False)
            except v.ParameterError as exc:
                raise v.ParameterError(f"runs[{members[doubt[j]].index}]: {exc}") from None


def _margin_of(dt, integrator, omega2, rate):
    """The margin of :func:`_margins` from ``omega^2`` [1/s^2] and the damping rate [1/s]."""
    if integrator == "semi_implicit_euler":
        return dt * dt * omega2 / 4.0 + dt * rate / 2.0
    return dt * dt * omega2 / _STABILITY["rk4"] ** 2 + dt * rate / 2.785


def _margin_bound(arm, q0, dt, integrator, k, A, B):
    """An upper bound of :func:`_margins`'s margin, ``(R, P)``, without eigenvalues.

    ``M^-1 K`` and ``M^-1 D`` are similar to positive semi-definite matrices,
    so their largest eigenvalue is at most their trace, ``sum(K * M^-1)``;
    and the margin grows with both. With ``K = k J^T J + diag(A)`` the trace is
    ``k sum(J^T J * M^-1) + A . diag(M^-1)``, linear in the gains.
    """
    tr_jj, diag = _trace_terms(arm, q0)
    tr_k = k[:, None] * tr_jj[None] + A @ diag.T
    tr_d = B @ diag.T
    return _margin_of(dt, integrator, tr_k, tr_d)


@functools.lru_cache(maxsize=256)
def _trace_terms(arm: ArmParams, q0: tuple[float, ...]):
    """``sum(J^T J * M^-1)`` ``(P,)`` and ``diag(M^-1)`` ``(P, n)`` at the checked postures."""
    _, Linv, JtJ = _postures_and_inverse_mass(arm, q0)
    Minv = np.swapaxes(Linv, 1, 2) @ Linv  # (P, n, n)
    terms = (JtJ * Minv).sum(axis=(1, 2)), np.diagonal(Minv, axis1=1, axis2=2).copy()
    for arr in terms:  # cached: shared by every later call
        arr.setflags(write=False)
    return terms


def _margins(arm, q0, dt, integrator, k, A, B):
    """Stability margins (1 = the linear limit), ``(R, P)``: R gain sets, P postures."""
    qs, Linv, JtJ = _postures_and_inverse_mass(arm, q0)
    n = arm.n_joints
    eye = np.eye(n)
    K = k[:, None, None, None] * JtJ[None] + A[:, None, :, None] * eye  # (R, P, n, n)
    D = B[:, None, :, None] * eye  # (R, 1, n, n)
    Lt = np.swapaxes(Linv, 1, 2)[None]
    eig_k = np.linalg.eigvalsh(Linv[None] @ K @ Lt)[..., -1]
    eig_d = np.linalg.eigvalsh(Linv[None] @ D @ Lt)[..., -1]
    omega = np.sqrt(np.maximum(eig_k, 0.0))
    # conservative bound from the modal stability regions: an oscillator with
    # frequency w and damping rate r is stable under semi-implicit Euler for
    # (dt w)^2 + 2 dt r < 4, and roughly under RK4 for (dt w / 2.83)^2 + dt r / 2.79 < 1
    return _margin_of(dt, integrator, omega * omega, eig_d), omega, eig_d, qs


def _judge(margin, omega, rate, qs, dt, integrator, *, warn: bool) -> None:
    """Raise (unstable) or warn (within a factor 2) for one run's margins over the postures."""
    worst = int(np.argmax(margin))
    where = (
        "at the start posture"
        if worst == 0
        else f"at q = {np.round(qs[worst], 3).tolist()} rad (one of {N_CHECK_POSTURES} "
        "postures sampled over the joint space beside the start posture)"
    )
    advice = "" if integrator == "rk4" else ", or use integrator='rk4'"
    if margin[worst] >= 1.0:
        dt_max = dt / math.sqrt(margin[worst])
        raise v.ParameterError(
            f"dt [s] = {dt!r} is unstable for this arm and these gains with {integrator}: "
            f"{where} the stiffest closed-loop mode has {omega[worst]:.4g} rad/s and damping "
            f"rate {rate[worst]:.4g} 1/s, so dt must be below about {dt_max:.3g} s{advice}"
        )
    if warn and margin[worst] >= CAUTION_MARGIN:
        warnings.warn(
            f"dt [s] = {dt!r} is within a factor {1 / math.sqrt(margin[worst]):.2g} of the "
            f"linear stability limit with {integrator} ({where}): the check linearises the "
            "loop without gravity and velocity terms, and such a step can still diverge; "
            f"a dt below {dt * math.sqrt(CAUTION_MARGIN / margin[worst]):.3g} s keeps a factor 2"
            f"{advice}",
            v.TacitarmWarning,
            stacklevel=4,
        )
