"""Joint-torque decomposition of a run: net, interaction, gravitational and muscle torque.

The analysis of Bastian et al. (1996) and Gribble and Ostry (1999), on the
model side of the controller wall: it reads a recorded
:class:`~tacitarm.SimulationResult` and the plant's equations of motion
(:mod:`tacitarm.model`); no controller sees it.

Convention
----------
The equations of motion of the chain are

    M(q) qdd + h(q, qd) + g(q) + D qd = tau + tau_ext,

with ``M`` the mass matrix (joint armature included,
:func:`~tacitarm.model.mass_matrix`), ``h`` the velocity-product (Coriolis and
centripetal) torques (:func:`~tacitarm.model.bias_torque`), ``g`` the torque
that gravity needs resisting (:func:`~tacitarm.model.gravity_torque`), ``tau`` the
controller's torque (feedback plus feedforward) and ``tau_ext`` the joint
torque of a force field at the hand (zero without one); ``D`` is the joints'
viscous damping (:func:`~tacitarm.model.damping_torque`, zero for the paper's
arm). Each part is a torque
*acting on* joint ``i`` (on the segments distal to it), in Bastian's sign, so
that for every joint and instant

    net = muscle + interaction + gravity + external + damping,

with

``net``
    ``M_ii(q) qdd_i`` [N m]: the joint's own inertial term, the torque that
    accelerates the joint as though the others stood still.
``interaction``
    ``-(sum_{j != i} M_ij(q) qdd_j + h_i(q, qd))`` [N m]: the torque the motion
    of the other segments applies to the joint; :attr:`TorqueDecomposition.interaction_inertial`
    (``-sum_{j != i} M_ij qdd_j``) and :attr:`~TorqueDecomposition.interaction_velocity`
    (``-h_i``) are its two parts.
``gravity``
    ``-g_i(q)`` [N m]: the torque gravity applies.
``muscle``
    ``tau_fb + tau_ff`` [N m]: the controller's torque (the "muscle torque"
    that Bastian computes as the residual), with
    :attr:`~TorqueDecomposition.muscle_fb` and :attr:`~TorqueDecomposition.muscle_ff`.
``external``
    ``tau_ext`` [N m]: the field's torque, zero without a field.
``damping``
    ``-D qd`` [N m]: the torque the joints' viscous damping applies, zero for
    an undamped arm.
``noise``
    [N m]: the motor noise of a run with ``motor_noise`` (the plant's torque
    minus the recorded command, which the result does not store, recovered
    from the motion with ``acceleration="difference"``); zero otherwise, and
    then part of the identity ``net = muscle + noise + interaction + gravity
    + external + damping``.

A muscle torque that *compensates* the interaction torque opposes it:
``muscle ~ -interaction``. :func:`interaction_compensation` measures how much
of it the feedforward (or the whole muscle torque) cancels.

Accelerations
-------------
Row ``j`` of a result holds the state at ``t_j`` and the torque held over
``[t_j, t_j + dt)``. With ``acceleration="difference"`` the acceleration of row
``j`` is ``(qd_{j+1} - qd_j) / dt`` (the last row uses ``final_qd``). For
semi-implicit Euler, on either engine, this is exactly the acceleration the
engine applied over the step, computed from the state at the step's start and
the held torque, so the decomposition rests on the recorded series alone and
the identity tests the engine against our model (to about 1e-13 N m for
MuJoCo). For RK4 the difference is the step's *average* acceleration, which
differs from the start-of-step one by ``O(dt)``; ``acceleration="model"``
(the default there) solves our model at the step's start with the held torque
instead: the decomposition of the instantaneous dynamics at each recorded
instant, exact for the model by construction (the identity then checks only
the rounding). ``"auto"`` picks ``"difference"`` for semi-implicit Euler with
every step recorded and ``"model"`` otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tacitarm import _validation as v
from tacitarm.arm import kinematics
from tacitarm.engines.fields import field_from_dict
from tacitarm.metrics.cycles import segment_rows
from tacitarm.model import bias_torque, damping_torque, gravity_torque, mass_matrix
from tacitarm.result import SimulationResult

__all__ = [
    "ACCELERATIONS",
    "COMPENSATING_SIGNALS",
    "Compensation",
    "TorqueDecomposition",
    "decompose_torques",
    "interaction_compensation",
    "last_cycle_rows",
]

ACCELERATIONS = ("auto", "difference", "model")
COMPENSATING_SIGNALS = ("ff", "muscle", "fb")


def _field_torque(result: SimulationResult) -> np.ndarray:
    """Joint torques [N m] of the run's force field at each row (zeros without one)."""
    if result.field is None:
        return np.zeros_like(result.q)

    fld = field_from_dict(result.field)
    lengths = result.arm.lengths
    out = np.empty_like(result.q)
    for j in range(result.q.shape[0]):
        jac = kinematics.jacobian(lengths, result.q[j])
        out[j] = fld.joint_torque(result.t[j], result.q[j], result.qd[j], result.endpoint[j], jac)
    return out


# --- the decomposition ------------------------------------------------------------------
@dataclass(frozen=True)
class TorqueDecomposition:
    """The torques of a run, part by part (see the module docstring for the convention).

    Every series has one row per recorded row of the run (or of the slice taken
    with :meth:`rows`) and one column per joint, in [N m].

    Attributes
    ----------
    t : ndarray, shape (N,)
        Time [s].
    qdd : ndarray, shape (N, n)
        The accelerations used [rad/s^2].
    net : ndarray, shape (N, n)
        ``M_ii qdd_i`` [N m].
    interaction_inertial, interaction_velocity : ndarray, shape (N, n)
        ``-sum_{j != i} M_ij qdd_j`` and ``-h_i`` [N m].
    gravity : ndarray, shape (N, n)
        ``-g_i(q)`` [N m].
    muscle_fb, muscle_ff : ndarray, shape (N, n)
        The controller's feedback and feedforward torques [N m].
    external : ndarray, shape (N, n)
        The force field's joint torque [N m] (zeros without a field).
    noise : ndarray, shape (N, n)
        The motor noise [N m] (zeros for a run without ``motor_noise``).
    damping : ndarray, shape (N, n)
        The joints' damping torque ``-D qd`` [N m] (zeros for an undamped arm).
    acceleration : str
        How ``qdd`` was obtained: ``"difference"`` or ``"model"``.
    joint_names : tuple of str
    dt : float
        Step [s].
    """

    t: np.ndarray
    qdd: np.ndarray
    net: np.ndarray
    interaction_inertial: np.ndarray
    interaction_velocity: np.ndarray
    gravity: np.ndarray
    muscle_fb: np.ndarray
    muscle_ff: np.ndarray
    external: np.ndarray
    noise: np.ndarray
    damping: np.ndarray
    acceleration: str
    joint_names: tuple[str, ...]
    dt: float

    def __post_init__(self) -> None:
        for name in _ARRAYS:
            getattr(self, name).setflags(write=False)

    @property
    def interaction(self) -> np.ndarray:
        """Interaction torque [N m], inertial plus velocity-product part."""
        return self.interaction_inertial + self.interaction_velocity

    @property
    def muscle(self) -> np.ndarray:
        """Muscle (controller) torque [N m], feedback plus feedforward."""
        return self.muscle_fb + self.muscle_ff

    @property
    def residual(self) -> np.ndarray:
        """``net - (muscle + noise + interaction + gravity + external + damping)`` [N m]:
        zero up to rounding."""
        return self.net - (
            self.muscle
            + self.noise
            + self.interaction
            + self.gravity
            + self.external
            + self.damping
        )

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return int(self.net.shape[1])

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def rows(self, start: int, stop: int) -> TorqueDecomposition:
        """The decomposition of rows ``[start, stop)``."""
        n_rows = len(self)
        start, stop = int(start), int(stop)
        if not 0 <= start < stop <= n_rows:
            raise v.ParameterError(
                f"rows [start, stop) must satisfy 0 <= start < stop <= {n_rows}, "
                f"got [{start}, {stop})"
            )
        sliced = {name: np.array(getattr(self, name)[start:stop]) for name in _ARRAYS}
        return TorqueDecomposition(
            **sliced, acceleration=self.acceleration, joint_names=self.joint_names, dt=self.dt
        )

    def joint(self, joint: int | str) -> int:
        """Index of ``joint`` (an index or a name such as ``"elbow"``)."""
        if isinstance(joint, str):
            return self.joint_names.index(v.choice("joint", joint, self.joint_names))
        if isinstance(joint, bool) or not isinstance(joint, int | np.integer):
            raise v.ParameterError(
                f"joint must be an index or one of {list(self.joint_names)}, got {joint!r}"
            )
        if not -self.n_joints <= int(joint) < self.n_joints:
            raise v.ParameterError(
                f"joint must be an index in [0, {self.n_joints}) or one of "
                f"{list(self.joint_names)}, got {joint!r}"
            )
        return int(joint) % self.n_joints

    def parts(self, joint: int | str) -> dict[str, np.ndarray]:
        """The four torques of Bastian's figures at one joint [N m]: net, interaction, gravity,
        muscle (and external, noise, damping where a field, motor noise or damping acts)."""
        i = self.joint(joint)
        out = {
            "net": self.net[:, i],
            "interaction": self.interaction[:, i],
            "gravity": self.gravity[:, i],
            "muscle": self.muscle[:, i],
        }
        if np.any(self.external[:, i]):
            out["external"] = self.external[:, i]
        if np.any(self.noise[:, i]):
            out["noise"] = self.noise[:, i]
        if np.any(self.damping[:, i]):
            out["damping"] = self.damping[:, i]
        return out


_ARRAYS = (
    "t",
    "qdd",
    "net",
    "interaction_inertial",
    "interaction_velocity",
    "gravity",
    "muscle_fb",
    "muscle_ff",
    "external",
    "noise",
    "damping",
)


def _record_stride(result: SimulationResult) -> int:
    return int(result.settings.get("record_stride", 1))


def decompose_torques(result: SimulationResult, acceleration: str = "auto") -> TorqueDecomposition:
    """Split each joint's torque along ``result`` into net, interaction, gravity and muscle.

    Parameters
    ----------
    result : SimulationResult
        A recorded run (``record="full"``; ``"every:K"`` only with
        ``acceleration="model"``).
    acceleration : {"auto", "difference", "model"}
        How to obtain the accelerations (see the module docstring): ``"auto"``
        takes ``"difference"`` for semi-implicit Euler with every step recorded,
        ``"model"`` otherwise.

    Returns
    -------
    TorqueDecomposition
        Its :attr:`~TorqueDecomposition.residual` is zero up to rounding (about
        1e-13 N m on either engine for the paper's runs).

    Raises
    ------
    ParameterError
        For an unknown ``acceleration``, or ``"difference"`` on a result that
        does not record every step.
    """
    if not isinstance(result, SimulationResult):
        raise v.ParameterError(f"result must be a SimulationResult, got {type(result).__name__}")
    acceleration = v.choice("acceleration", acceleration, ACCELERATIONS)
    stride = _record_stride(result)
    integrator = str(result.settings.get("integrator", "semi_implicit_euler"))
    if acceleration == "auto":
        acceleration = (
            "difference" if integrator == "semi_implicit_euler" and stride == 1 else "model"
        )
    noisy = bool(result.settings.get("motor_noise") or 0.0)
    if noisy and acceleration == "model":
        raise v.ParameterError(
            "acceleration 'model' needs the torque the plant received, which a run with "
            f"motor_noise = {result.settings.get('motor_noise')!r} does not record: use "
            "acceleration='difference' (semi-implicit Euler, record='full')"
        )
    if noisy and acceleration == "difference" and integrator != "semi_implicit_euler":
        raise v.ParameterError(
            f"a run with motor noise can be decomposed only with semi-implicit Euler, whose "
            f"velocity difference is the step's acceleration; this one used {integrator!r}"
        )
    if acceleration == "difference" and stride != 1:
        raise v.ParameterError(
            f"acceleration 'difference' needs every step recorded (record='full'); this "
            f"result records every {stride} steps: use acceleration='model'"
        )
    arm = result.arm
    q = np.asarray(result.q, dtype=float)
    qd = np.asarray(result.qd, dtype=float)
    fb = np.asarray(result.tau_fb, dtype=float)
    ff = np.asarray(result.tau_ff, dtype=float)
    if q.shape[0] == 0:
        raise v.ParameterError("result has no recorded rows to decompose")
    M = mass_matrix(arm, q)
    h = bias_torque(arm, q, qd)
    g = gravity_torque(arm, q)
    d = damping_torque(arm, qd)
    ext = _field_torque(result)
    if acceleration == "difference":
        qd_next = np.vstack([qd[1:], np.asarray(result.final_qd, dtype=float)[None]])
        qdd = (qd_next - qd) / result.dt
    else:
        rhs = fb + ff + ext - h - g - d
        qdd = np.linalg.solve(M, rhs[:, :, None])[:, :, 0]
    diag = np.einsum("kii->ki", M)
    net = diag * qdd
    full = np.einsum("kij,kj->ki", M, qdd)
    noise = full + h + g + d - (fb + ff + ext) if noisy else np.zeros_like(qdd)
    return TorqueDecomposition(
        t=np.array(result.t, dtype=float),
        qdd=qdd,
        net=net,
        interaction_inertial=-(full - net),
        interaction_velocity=-h,
        gravity=-g,
        muscle_fb=np.array(fb),
        muscle_ff=np.array(ff),
        external=ext,
        noise=noise,
        damping=-d,
        acceleration=acceleration,
        joint_names=tuple(arm.joint_names),
        dt=result.dt,
    )


def last_cycle_rows(result: SimulationResult) -> tuple[int, int]:
    """Rows ``[start, stop)`` of the last whole cycle (or trial) of ``result``.

    Raises
    ------
    ParameterError
        When the run holds no whole cycle.
    """

    bounds = segment_rows(result)
    if bounds.shape[0] == 0:
        raise v.ParameterError(
            "result must hold at least one whole cycle; it lasts "
            f"{result.t.shape[0] * result.sample_dt:g} s"
        )
    return int(bounds[-1, 0]), int(bounds[-1, 1])


# --- compensation ---------------------------------------------------------------------
@dataclass(frozen=True)
class Compensation:
    """How much of the interaction torque a torque signal cancels, per joint.

    With ``x = -interaction`` (the torque that would cancel it) and ``y`` the
    signal (``"ff"``: the feedforward; ``"muscle"``: the whole controller
    torque; ``"fb"``: the feedback), over the rows analysed, each centred on
    its mean:

    Attributes
    ----------
    signal : str
        Which signal: ``"ff"``, ``"muscle"`` or ``"fb"``.
    joint_names : tuple of str
    correlation : ndarray, shape (n,)
        Pearson correlation of ``x`` and ``y`` [-] (NaN where either is constant).
    slope : ndarray, shape (n,)
        Least-squares slope of ``y`` on ``x`` [-]: 1 where the signal carries the
        whole interaction torque's opposite, 0 where it ignores it.
    cancelled : ndarray, shape (n,)
        ``1 - var(interaction + y) / var(interaction)`` [-]: the fraction of the
        interaction torque's variance that adding the signal removes (1: fully
        cancelled; 0: no better than nothing; negative: it adds variance).
    interaction_rms, net_rms : ndarray, shape (n,)
        RMS of the centred interaction and net torques [N m].
    signal_mean, signal_rms : ndarray, shape (n,)
        Mean of the signal and RMS of its centred part [N m]: a feedforward that
        is mostly a constant offset has ``signal_rms`` small beside ``|signal_mean|``.
    gravity_hold : ndarray, shape (n,)
        Mean torque needed to hold the arm against gravity, ``mean(-gravity)`` [N m],
        to compare with ``signal_mean``.
    t_start, t_stop : float
        Time span analysed [s], ``[t_start, t_stop)``.
    """

    signal: str
    joint_names: tuple[str, ...]
    correlation: np.ndarray
    slope: np.ndarray
    cancelled: np.ndarray
    interaction_rms: np.ndarray
    net_rms: np.ndarray
    signal_mean: np.ndarray
    signal_rms: np.ndarray
    gravity_hold: np.ndarray
    t_start: float
    t_stop: float

    def __post_init__(self) -> None:
        for name in (
            "correlation",
            "slope",
            "cancelled",
            "interaction_rms",
            "net_rms",
            "signal_mean",
            "signal_rms",
            "gravity_hold",
        ):
            getattr(self, name).setflags(write=False)

    def to_dict(self) -> dict:
        """Plain JSON-ready values, per joint by name (NaN as ``None``)."""

        def per_joint(a: np.ndarray) -> dict[str, float | None]:
            return {
                nm: (None if not np.isfinite(x) else float(x))
                for nm, x in zip(self.joint_names, a, strict=True)
            }

        return {
            "signal": self.signal,
            "t_start_s": self.t_start,
            "t_stop_s": self.t_stop,
            "correlation": per_joint(self.correlation),
            "slope": per_joint(self.slope),
            "cancelled": per_joint(self.cancelled),
            "interaction_rms_nm": per_joint(self.interaction_rms),
            "net_rms_nm": per_joint(self.net_rms),
            "signal_mean_nm": per_joint(self.signal_mean),
            "signal_rms_nm": per_joint(self.signal_rms),
            "gravity_hold_nm": per_joint(self.gravity_hold),
        }


def _signal(dec: TorqueDecomposition, signal: str) -> np.ndarray:
    return {"ff": dec.muscle_ff, "muscle": dec.muscle, "fb": dec.muscle_fb}[signal]


def interaction_compensation(
    source: SimulationResult | TorqueDecomposition,
    signal: str = "ff",
    *,
    rows: tuple[int, int] | None = None,
) -> Compensation:
    """Does ``signal`` come to cancel the interaction torque? Numbers per joint.

    Parameters
    ----------
    source : SimulationResult or TorqueDecomposition
        A run (decomposed with :func:`decompose_torques`) or its decomposition.
    signal : {"ff", "muscle", "fb"}
        The torque compared with ``-interaction``: tacit learning's feedforward
        (``"ff"``, zero for PD), the whole controller torque (``"muscle"``, the
        measure for a feedback-only controller) or the feedback alone.
    rows : (int, int), optional
        Rows ``[start, stop)`` to analyse; by default the last whole cycle of a
        result (a decomposition: all its rows).

    Returns
    -------
    Compensation
    """
    signal = v.choice("signal", signal, COMPENSATING_SIGNALS)
    if isinstance(source, SimulationResult):
        if rows is None:
            rows = last_cycle_rows(source)
        dec = decompose_torques(source)
    elif isinstance(source, TorqueDecomposition):
        dec = source
    else:
        raise v.ParameterError(
            "source must be a SimulationResult or a TorqueDecomposition, got "
            f"{type(source).__name__}"
        )
    if rows is not None:
        dec = dec.rows(*rows)
    if len(dec) < 3:
        raise v.ParameterError(f"need at least 3 rows to compare torques, got {len(dec)}")
    x = -dec.interaction
    y = _signal(dec, signal)
    xc = x - x.mean(axis=0)
    yc = y - y.mean(axis=0)
    sxx = np.einsum("ki,ki->i", xc, xc)
    syy = np.einsum("ki,ki->i", yc, yc)
    sxy = np.einsum("ki,ki->i", xc, yc)
    tiny = 1e-300
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = np.where((sxx > tiny) & (syy > tiny), sxy / np.sqrt(sxx * syy), np.nan)
        slope = np.where(sxx > tiny, sxy / sxx, np.nan)
        rem = yc - xc  # interaction + signal, centred
        cancelled = np.where(sxx > tiny, 1.0 - np.einsum("ki,ki->i", rem, rem) / sxx, np.nan)
    nc = dec.net - dec.net.mean(axis=0)
    n_rows = len(dec)
    step = float(dec.t[1] - dec.t[0]) if n_rows > 1 else dec.dt
    return Compensation(
        signal=signal,
        joint_names=dec.joint_names,
        correlation=corr,
        slope=slope,
        cancelled=cancelled,
        interaction_rms=np.sqrt(sxx / n_rows),
        net_rms=np.sqrt(np.einsum("ki,ki->i", nc, nc) / n_rows),
        signal_mean=y.mean(axis=0),
        signal_rms=np.sqrt(syy / n_rows),
        gravity_hold=-dec.gravity.mean(axis=0),
        t_start=float(dec.t[0]),
        t_stop=float(dec.t[-1] + step),
    )
