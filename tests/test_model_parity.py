"""One model of the chain, checked everywhere it is written.

:mod:`tacitarm.model` is the numpy statement of the dynamics; the compiled
kernel (:mod:`tacitarm.engines.native._kernels`) and the CasADi expressions
(:mod:`tacitarm.optimal.casadi_dynamics`) are the same equations written for
speed and for the optimiser. Here all three meet, on random arms of 2 to 6
joints whose armature, damping and load are all non-zero (the parameters that a
copy of the equations can forget), and the numpy model meets itself: one state
against a batch, and an independent sum over the bodies.

Tolerances are forward-error bounds of float64 arithmetic with ``eps`` the unit
roundoff (2.2e-16), each given beside its test; they are a few times the
largest error seen over 3000 random states, and orders of magnitude below the
size of any modelling slip (an armature of 1e-4 to 2e-3 kg m^2 on mass-matrix
entries of 1e-3 to 1 kg m^2).
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import tacitarm
from conftest import random_arm
from tacitarm.arm import kinematics
from tacitarm.arm.kinematics import trig_kernel
from tacitarm.arm.model import ArmParams
from tacitarm.engines.native import NativeEngine, _kernels
from tacitarm.model import (
    bias_torque,
    damping_torque,
    forward_dynamics,
    gravity_torque,
    inverse_dynamics,
    lumped,
    mass_matrix,
    mechanical_energy,
)

EPS = np.finfo(float).eps
JOINTS = [2, 3, 4, 5, 6]


def full_arm(rng: np.random.Generator, n: int) -> ArmParams:
    """A random arm (human ranges) with armature, damping, a load and its inertia, all > 0."""
    base = random_arm(rng, n, load=False)
    return ArmParams(
        base.segments,
        load_mass=rng.uniform(0.2, 1.0),
        damping=tuple(rng.uniform(0.005, 0.05, n)),
        armature=tuple(rng.uniform(1e-4, 2e-3, n)),
        load_inertia=rng.uniform(1e-5, 5e-4),
    )


def _rng(n: int, salt: int = 0) -> np.random.Generator:
    return np.random.default_rng([20240601, n, salt])


def _states(rng: np.random.Generator, shape: tuple[int, ...], n: int):
    q = rng.uniform(-np.pi, np.pi, (*shape, n))
    qd = rng.normal(0.0, 3.0, (*shape, n))
    return q, qd


# --- (a) the batched mass matrix is the single one, armature included ----------------------
def reference_mass_matrix(arm: ArmParams, q: np.ndarray) -> np.ndarray:
    """``M(q)`` of one posture by summing over the bodies (independent of the lumped form).

    ``M = sum_k m_k Jc_k^T Jc_k + I_k s_k s_k^T + diag(armature)``, with ``Jc_k``
    the Jacobian of body ``k``'s centre of mass and ``s_k`` the row of ones up to
    joint ``k`` (segment ``k`` turns at ``qd_0 + ... + qd_k``); the load is a point
    mass at the tip with its own inertia on the last segment.
    """
    n = arm.n_joints
    phi = np.cumsum(q)
    lever = np.stack([np.cos(phi), np.sin(phi)])  # d(position)/d(phi_a) per unit length
    M = np.diag(np.array(arm.armature, dtype=float))
    for k, seg in enumerate(arm.segments):
        r = np.zeros(n)
        r[:k] = arm.lengths[:k]
        r[k] = seg.com
        jc = np.cumsum((lever * r)[:, ::-1], axis=1)[:, ::-1]  # d p_k / d theta
        s = (np.arange(n) <= k).astype(float)
        M += seg.mass * jc.T @ jc + seg.inertia * np.outer(s, s)
    jt = kinematics.jacobian(arm.lengths, q)
    M += arm.load_mass * jt.T @ jt + arm.load_inertia * np.ones((n, n))
    return M


def check_batched_mass_matrix(batched, arm: ArmParams, qs: np.ndarray) -> None:
    """Assert ``batched(arm, qs)`` equals, posture by posture, the single mass matrix.

    Each entry is a sum of ``n^2`` terms, each within a few ulps of
    ``max|M|``, so the batched and single evaluations may differ by
    ``n^2 eps max|M|`` (in practice they are equal bit for bit) and the
    independent body sum by a few times that (16 ``n^2 eps max|M|`` is allowed).
    A missing armature is off by at least 1e-4 kg m^2, some 1e10 times more.
    """
    n = arm.n_joints
    M = batched(arm, qs)
    assert M.shape == (*qs.shape, n)
    for idx in np.ndindex(qs.shape[:-1]):
        single = mass_matrix(arm, qs[idx])
        scale = np.abs(single).max()
        np.testing.assert_allclose(M[idx], single, rtol=0, atol=n**2 * EPS * scale)
        ref = reference_mass_matrix(arm, qs[idx])
        np.testing.assert_allclose(M[idx], ref, rtol=0, atol=16 * n**2 * EPS * scale)


@pytest.mark.parametrize("n", JOINTS)
def test_batched_mass_matrix_equals_the_single_one_with_armature(n):
    arm = full_arm(_rng(n), n)
    q, _ = _states(_rng(n, 1), (7,), n)
    check_batched_mass_matrix(mass_matrix, arm, q)  # the (N, n) batch of the analysis
    q3, _ = _states(_rng(n, 2), (3, 4), n)
    check_batched_mass_matrix(mass_matrix, arm, q3)  # any leading shape


@pytest.mark.parametrize("n", JOINTS)
def test_every_function_takes_one_state_or_a_batch(n):
    """Row by row, a batch gives what each state gives alone (the same code: 1 ulp slack)."""
    arm = full_arm(_rng(n), n)
    rng = _rng(n, 3)
    q, qd = _states(rng, (2, 3), n)
    qdd, tau = rng.normal(0.0, 10.0, (2, 3, n)), rng.normal(0.0, 1.0, (2, 3, n))
    batched = {
        "bias": bias_torque(arm, q, qd),
        "gravity": gravity_torque(arm, q),
        "damping": damping_torque(arm, qd),
        "inverse": inverse_dynamics(arm, q, qd, qdd),
        "forward": forward_dynamics(arm, q, qd, tau),
        "energy": mechanical_energy(arm, q, qd),
    }
    assert batched["energy"].shape == (2, 3)
    for key in ("bias", "gravity", "damping", "inverse", "forward"):
        assert batched[key].shape == (2, 3, n), key
    for idx in np.ndindex(2, 3):
        single = {
            "bias": bias_torque(arm, q[idx], qd[idx]),
            "gravity": gravity_torque(arm, q[idx]),
            "damping": damping_torque(arm, qd[idx]),
            "inverse": inverse_dynamics(arm, q[idx], qd[idx], qdd[idx]),
            "forward": forward_dynamics(arm, q[idx], qd[idx], tau[idx]),
            "energy": mechanical_energy(arm, q[idx], qd[idx]),
        }
        assert isinstance(single["energy"], float)
        for key, value in single.items():
            np.testing.assert_allclose(batched[key][idx], value, rtol=4 * EPS, atol=1e-300)
    # broadcasting: one posture against many velocities
    np.testing.assert_allclose(
        forward_dynamics(arm, q[0, 0], qd, tau),
        forward_dynamics(arm, np.broadcast_to(q[0, 0], q.shape), qd, tau),
        rtol=4 * EPS,
    )


def test_a_state_of_the_wrong_size_is_refused():
    arm = full_arm(_rng(3), 3)
    with pytest.raises(tacitarm.ParameterError, match="n = 3 joints"):
        mass_matrix(arm, np.zeros(4))
    with pytest.raises(tacitarm.ParameterError, match=r"qd \[rad/s\]"):
        bias_torque(arm, np.zeros(3), 0.0)


# --- (b) the compiled kernel ----------------------------------------------------------------
def kernel_acceleration(engine: NativeEngine, q, qd, tau) -> np.ndarray:
    """The compiled engine's joint accelerations [rad/s^2] at one state, with its own constants."""
    n = engine.arm.n_joints
    H, G, inertia, gravity, Ja, bd = engine.model_arrays
    s, c = np.empty(n), np.empty(n)
    trig_kernel(n, np.array(q, dtype=float), s, c)
    out = np.empty(n)
    _kernels.accel_kernel(
        n,
        H,
        G,
        inertia,
        gravity,
        Ja,
        bd,
        s,
        c,
        np.array(qd, dtype=float),
        np.array(tau, dtype=float),
        np.empty((n + 3, n)),
        out,
    )
    return out


@pytest.mark.parametrize("n", JOINTS)
def test_compiled_kernel_matches_the_model(n):
    """The kernel's accelerations against :func:`forward_dynamics` (batched, LAPACK solve).

    Both solve ``M a = b`` with a backward-stable method (the kernel: Cramer's
    rule for n <= 3, LDL^T beyond; numpy: LU) after forming ``M`` and ``b`` in
    a different order, so they differ by at most about
    ``eps (cond(M) |a| + |M^-1| |b|)`` (infinity norms; ``|b|`` the sum of the
    sizes of ``tau``, ``h``, ``g`` and ``B qd``). The largest ratio seen over 3000
    random states is 1.0; 16 is allowed. (For these arms ``cond(M)`` reaches
    1e4, so this is a relative error of up to ~1e-11, typically 1e-14.)
    """
    arm = full_arm(_rng(n), n)
    engine = NativeEngine(arm)
    lp = lumped(arm)
    constants = (lp.H, lp.G, lp.inertia, lp.gravity, lp.armature, lp.damping)
    for ours, model in zip(engine.model_arrays, constants, strict=True):
        np.testing.assert_array_equal(ours, model)  # the engine's constants are the model's
    rng = _rng(n, 4)
    N = 25
    q, qd = _states(rng, (N,), n)
    tau = rng.normal(0.0, 1.0, (N, n))
    expected = forward_dynamics(arm, q, qd, tau)
    M = mass_matrix(arm, q)
    rhs_size = sum(
        np.abs(x).max(axis=-1)
        for x in (tau, bias_torque(arm, q, qd), gravity_torque(arm, q), damping_torque(arm, qd))
    )
    for k in range(N):
        got = kernel_acceleration(engine, q[k], qd[k], tau[k])
        minv = np.linalg.norm(np.linalg.inv(M[k]), np.inf)
        bound = EPS * (
            np.linalg.cond(M[k], np.inf) * np.abs(expected[k]).max() + minv * rhs_size[k]
        )
        assert np.abs(got - expected[k]).max() <= 16 * bound, k


def test_one_engine_step_applies_the_model_acceleration():
    """A semi-implicit Euler step of the engine from a known state moves ``qd`` by ``dt a``.

    ``qd' = fma(dt, a, qd)``: rounded to ``eps |qd'|``, so the recovered acceleration
    is good to ``eps |qd'| / dt`` beside the model's (plus the kernel's own error).
    """
    n = 4
    arm = full_arm(_rng(n), n)
    q, qd = _states(_rng(n, 5), (), n)
    tau = _rng(n, 6).normal(0.0, 1.0, n)
    dt = 1e-6
    engine = NativeEngine(arm, dt, "semi_implicit_euler")
    engine.reset(q, qd)
    engine.step(tau)
    a = (engine.qd - qd) / dt
    expected = forward_dynamics(arm, q, qd, tau)
    np.testing.assert_allclose(a, expected, rtol=0, atol=4 * EPS * np.abs(engine.qd).max() / dt)
    np.testing.assert_allclose(inverse_dynamics(arm, q, qd, a), tau, rtol=0, atol=1e-8)


# --- (c) the CasADi model ------------------------------------------------------------------
@pytest.mark.parametrize("n", JOINTS)
def test_casadi_inverse_dynamics_matches_the_model(n):
    """The CasADi expressions against :func:`inverse_dynamics`.

    No solve: both are sums of a few ``n^2`` products and sines/cosines correct
    to an ulp or so, so they differ by at most about ``n eps`` times the sum of
    the sizes of the terms (``|M| |qdd| + |h| + |g| + |B qd|``). The largest
    error seen over 3000 random states is 3.3 ``eps`` of that size; ``4 n eps``
    is allowed.
    """
    ca = pytest.importorskip("casadi")
    from tacitarm.optimal.casadi_dynamics import inverse_dynamics_function

    arm = full_arm(_rng(n), n)
    rng = _rng(n, 7)
    N = 25
    q, qd = _states(rng, (N,), n)
    qdd = rng.normal(0.0, 10.0, (N, n))
    fn = inverse_dynamics_function(arm).map(N)
    got = np.array(fn(ca.DM(q.T), ca.DM(qd.T), ca.DM(qdd.T))).T
    expected = inverse_dynamics(arm, q, qd, qdd)
    M = mass_matrix(arm, q)
    size = np.einsum("kij,kj->ki", np.abs(M), np.abs(qdd)).max(axis=-1) + sum(
        np.abs(x).max(axis=-1)
        for x in (bias_torque(arm, q, qd), gravity_torque(arm, q), damping_torque(arm, qd))
    )
    err = np.abs(got - expected).max(axis=-1)
    assert np.all(err <= 4 * n * EPS * size), (err / (EPS * size)).max()


# --- the model's own floor ---------------------------------------------------------------
def test_the_model_imports_only_numpy_validation_and_the_arm():
    """``tacitarm.model`` stands on numpy, :mod:`tacitarm._validation` and :mod:`tacitarm.arm`."""
    allowed = ("numpy", "tacitarm._validation", "tacitarm.arm", "tacitarm.model")
    stdlib = {"__future__", "functools", "dataclasses", "typing", "collections"}
    root = Path(tacitarm.__file__).parent / "model"
    for path in sorted(root.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                names = (
                    [base] if base != "tacitarm" else [f"tacitarm.{a.name}" for a in node.names]
                )
            else:
                continue
            for name in names:
                ok = name.split(".")[0] in stdlib or any(
                    name == a or name.startswith(a + ".") for a in allowed
                )
                assert ok, (path.name, name)
