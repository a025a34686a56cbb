"""The Open Dynamics Engine (ODE) as a tacitarm engine.

ODE simulates rigid bodies in maximal coordinates: each segment is a free
body (position of its centre of mass, rotation, linear and angular
velocity), and hinge joints constrain the chain. All hinge axes are ``+z``
and the first body is hinged to the static world at the shoulder (the
origin), so the hinges alone keep the motion in the ``x-y`` plane (each
removes the other five relative degrees of freedom). Gravity is along ``-y``.

The bodies are built at the reference posture (every segment hanging down,
``q = 0``), where the hinges are anchored, so that a hinge angle is zero
there: the first hinge angle is tacitarm's ``theta1`` from the downward
vertical and every other one is relative to the previous segment,
counterclockwise positive (:mod:`tacitarm.arm.model`). ODE wraps hinge
angles into ``(-pi, pi]``; the engine unwraps them step by step, so ``q`` is
continuous like the native engine's.

The hand load is merged into the last body (combined mass, centre of mass
and inertia by the parallel-axis theorem, plus ``load_inertia``), which is
exact for a rigid load and equals :func:`tacitarm.model.lumped`'s treatment.
Damping is the joint torque ``-damping_i qd_i`` from the velocity at the
start of the step (as in the native engine). Armature (rotor inertia) has no
counterpart among ODE's bodies and joints and is refused.

Integrators
-----------
tacitarm's run has one of ``batch.INTEGRATORS``; this engine offers
``"semi_implicit_euler"``, which is ODE's own stepper: ``dWorldStep`` (or
``dWorldQuickStep``, see ``stepper``) updates the velocities with the
constraint forces solved implicitly, then the positions with the new
velocities: a first-order semi-implicit Euler step in maximal coordinates.
It is not the native engine's step in joint coordinates, so the two agree to
``O(dt)``, not to rounding. ODE has no fourth-order stepper (no ``"rk4"``).
"""

from __future__ import annotations

import ctypes
import math
import weakref

import numpy as np

from tacitarm import _validation as v
from tacitarm._registry import Param
from tacitarm.arm.model import ArmParams
from tacitarm.engines.base import ENGINES, Engine
from tacitarm.engines.ode import _kernels, _lib
from tacitarm.kernel import Kernel

__all__ = [
    "DEFAULT_CAPSULE_RADIUS",
    "DEFAULT_CFM",
    "DEFAULT_ERP",
    "DEFAULT_QUICK_ITERATIONS",
    "INERTIAS",
    "OPTIONS",
    "STEPPERS",
    "OdeEngine",
    "capsule_inertia",
    "ode_bodies",
]

#: ODE's steppers: ``"world"`` is ``dWorldStep`` (a direct, exact solve of the
#: constraint forces, O(m^3) in the constraint rows: fine for a chain of a few
#: links); ``"quick"`` is ``dWorldQuickStep`` (iterative SOR/PGS with a fixed
#: number of iterations, approximate, for large systems).
STEPPERS = ("world", "quick")

#: Where the bodies' moments of inertia come from: ``"given"`` (the arm's own
#: ``Segment.inertia``) or ``"geometry"`` (a capsule along the segment, of the
#: segment's mass and length and a radius: :func:`capsule_inertia`, ODE's
#: ``dMassSetCapsuleTotal``), as a model built from ODE's geoms would have them.
INERTIAS = ("given", "geometry")

#: ODE's own defaults, as ``dWorldCreate`` sets them in a double-precision build
#: (ODE 0.16 ``ode/src/objects.cpp``; read back with ``dWorldGetERP``/``dWorldGetCFM``
#: from libode8 0.16.2): error reduction 0.2, constraint force mixing 1e-10 (a
#: single-precision build has 1e-5), 20 iterations of the quick stepper.
DEFAULT_ERP = 0.2
DEFAULT_CFM = 1e-10
DEFAULT_QUICK_ITERATIONS = 20
#: Radius [m] of the capsules of ``inertia = "geometry"`` (about that of an upper arm
#: or forearm of 25-30 cm circumference); the paper gives none.
DEFAULT_CAPSULE_RADIUS = 0.04

_TWO_PI = 2.0 * math.pi


def capsule_inertia(mass: float, length: float, radius: float) -> float:
    """Moment of inertia [kg m^2] of a capsule about a transverse axis through its centre.

    The capsule is a cylinder of ``length`` [m] (the segment's length: the
    hemispherical caps of ``radius`` [m] reach beyond it) with a hemisphere at
    each end, of uniform density and total ``mass`` [kg]: ODE's formula
    (``dMassSetCapsule`` then ``dMassAdjust``, that is ``dMassSetCapsuleTotal``,
    ODE 0.16 ``ode/src/mass.cpp``).
    """
    cyl = math.pi * radius * radius * length
    caps = 4.0 / 3.0 * math.pi * radius**3
    per = cyl * (0.25 * radius**2 + length**2 / 12.0) + caps * (
        0.4 * radius**2 + 0.375 * radius * length + 0.25 * length**2
    )
    return mass * per / (cyl + caps)


def ode_bodies(
    arm: ArmParams, inertia: str = "given", capsule_radius: float = DEFAULT_CAPSULE_RADIUS
) -> list[tuple[float, float, float]]:
    """The arm's bodies as ODE gets them: ``(mass [kg], com [m], inertia [kg m^2])``.

    ``com`` is the distance of the centre of mass from the body's proximal
    joint along the segment and ``inertia`` its moment about the centre of
    mass, for rotation in the plane. With ``inertia = "geometry"`` a segment's
    own moment is :func:`capsule_inertia` of its mass, length and
    ``capsule_radius`` [m] instead of ``Segment.inertia`` (its centre of mass
    stays where the arm puts it). The hand load (mass at the endpoint and
    ``load_inertia``) is merged into the last body.

    Raises
    ------
    ParameterError
        For a body without mass or without inertia: ODE needs a positive
        definite mass matrix for every body.
    """
    inertia = v.choice("inertia", inertia, INERTIAS)
    radius = v.real("capsule_radius [m]", capsule_radius, positive=True)
    out = []
    n = arm.n_joints
    for i, seg in enumerate(arm.segments):
        own = seg.inertia if inertia == "given" else capsule_inertia(seg.mass, seg.length, radius)
        mass, com, moment = seg.mass, seg.com, own
        if i == n - 1:
            moment += arm.load_inertia
            if arm.load_mass > 0.0:
                m = mass + arm.load_mass
                c = (mass * com + arm.load_mass * seg.length) / m
                moment += mass * (com - c) ** 2 + arm.load_mass * (seg.length - c) ** 2
                mass, com = m, c
        if mass <= 0.0 or moment <= 0.0:
            raise v.ParameterError(
                f"segment {i} ({seg.name or arm.joint_names[i]}) needs mass [kg] > 0 and inertia "
                f"[kg m^2] > 0 for ODE, which requires a positive definite mass of every body; "
                f"got mass {mass!r}, inertia {moment!r}"
            )
        out.append((mass, com, moment))
    return out


def _destroy(lib: ctypes.CDLL, world: int, threading: int) -> None:
    lib.dWorldDestroy(world)  # first: the world holds its threading implementation
    lib.dThreadingFreeImplementation(threading)


class OdeEngine(Engine):
    """The arm simulated by the Open Dynamics Engine (needs the ODE shared library).

    Parameters
    ----------
    arm : ArmParams
        The plant; every segment needs mass > 0 and inertia > 0, and the
        armature must be 0.
    dt : float
        Step [s].
    integrator : {"semi_implicit_euler"}
        ODE's first-order stepper (see the module notes).
    stepper : {"world", "quick"}
        ``dWorldStep`` (default: direct solve) or ``dWorldQuickStep``
        (iterative; ``quick_iterations`` sweeps per step).
    quick_iterations : int
        Iterations of ``dWorldQuickStep`` per step, >= 1 (ODE's default is 20).
    erp : float
        Error reduction parameter in ``[0, 1]``: the fraction of the joints'
        position error corrected per step (ODE's default 0.2).
    cfm : float
        Constraint force mixing, >= 0 (ODE's units: constraint violation per
        unit of constraint force): 0 makes the hinges rigid, more lets them
        give. Default 1e-10, ODE's own in a double-precision build.
    inertia : {"given", "geometry"}
        The bodies' moments of inertia: the arm's (default) or those of
        capsules of the segments' masses and lengths (:func:`ode_bodies`).
    capsule_radius_m : float
        Radius [m] of those capsules, > 0 (default 0.04; used only with
        ``inertia = "geometry"``).

    Raises
    ------
    ParameterError
        Where ODE is not installed (the message says how to install it), for
        a non-zero armature, or for a body without mass or inertia.

    Notes
    -----
    Runs take the compiled loop, which calls ODE's functions by symbol
    (:meth:`kernel`); :meth:`step` (the plain-Python loop, for controllers
    without a kernel) makes about ``3 n + 1`` calls through ctypes a step.
    """

    name = "ode"
    integrators = ("semi_implicit_euler",)

    def __init__(
        self,
        arm: ArmParams,
        dt: float = 1e-3,
        integrator: str = "semi_implicit_euler",
        *,
        stepper: str = "world",
        quick_iterations: int = DEFAULT_QUICK_ITERATIONS,
        erp: float = DEFAULT_ERP,
        cfm: float = DEFAULT_CFM,
        inertia: str = "given",
        capsule_radius_m: float = DEFAULT_CAPSULE_RADIUS,
    ) -> None:
        super().__init__(arm, dt, integrator)
        self.stepper = v.choice("stepper", stepper, STEPPERS)
        self.quick_iterations = v.integer("quick_iterations", quick_iterations, minimum=1)
        self.erp = v.real("erp", erp, nonnegative=True)
        if self.erp > 1.0:
            raise v.ParameterError(f"erp must lie in [0, 1], got {self.erp!r}")
        self.cfm = v.real("cfm", cfm, nonnegative=True)
        self.inertia = v.choice("inertia", inertia, INERTIAS)
        self.capsule_radius_m = v.real("capsule_radius_m [m]", capsule_radius_m, positive=True)
        armature = np.asarray(arm.armature, dtype=float)
        if np.any(armature != 0.0):
            raise v.ParameterError(
                f"engine 'ode' cannot model armature (rotor inertia), which ODE's bodies and "
                f"joints have no counterpart for; got armature [kg m^2] = {armature.tolist()!r}: "
                f"set it to 0 or use engine 'native' or 'mujoco'"
            )
        self.bodies_params = ode_bodies(arm, self.inertia, self.capsule_radius_m)
        lib = _lib.load()
        lib.dAllocateODEDataForThread(0xFFFFFFFF)
        self._lib = lib
        n = arm.n_joints
        self._world = lib.dWorldCreate()
        # a threading implementation of the world's own (self-threaded: it steps in the
        # calling thread), so that runs on several threads step their worlds at once
        self._threading = lib.dThreadingAllocateSelfThreadedImplementation()
        lib.dWorldSetStepThreadingImplementation(
            self._world,
            lib.dThreadingImplementationGetFunctions(self._threading),
            self._threading,
        )
        self._finalizer = weakref.finalize(self, _destroy, lib, self._world, self._threading)
        lib.dWorldSetGravity(self._world, 0.0, -arm.gravity, 0.0)
        lib.dWorldSetERP(self._world, self.erp)
        lib.dWorldSetCFM(self._world, self.cfm)
        lib.dWorldSetQuickStepNumIterations(self._world, self.quick_iterations)
        self._step_fn = lib.dWorldStep if self.stepper == "world" else lib.dWorldQuickStep
        self._angle = lib.dJointGetHingeAngle
        self._rate = lib.dJointGetHingeAngleRate
        self._add = lib.dJointAddHingeTorque
        self._lengths = arm.lengths
        self._coms = np.array([b[1] for b in self.bodies_params])
        self._damping = np.array(arm.damping, dtype=float)
        self._bodies: list[int] = []
        self._joints: list[int] = []
        mass = _lib.DMass()
        y = 0.0  # proximal joint of segment i at the reference posture, hanging down
        for i, (m, com, inertia) in enumerate(self.bodies_params):
            body = lib.dBodyCreate(self._world)
            lib.dMassSetZero(ctypes.byref(mass))
            # the off-plane moments never act (the hinges hold the plane); any positive
            # value makes the body's mass positive definite, as ODE requires
            lib.dMassSetParameters(
                ctypes.byref(mass), m, 0.0, 0.0, 0.0, inertia, inertia, inertia, 0.0, 0.0, 0.0
            )
            lib.dBodySetMass(body, ctypes.byref(mass))
            lib.dBodySetPosition(body, 0.0, y - com, 0.0)
            joint = lib.dJointCreateHinge(self._world, None)
            # body1 = this segment, body2 = the previous one (None: the static world):
            # the hinge angle is this segment's turn relative to the previous one
            lib.dJointAttach(joint, body, self._bodies[-1] if i else None)
            lib.dJointSetHingeAnchor(joint, 0.0, y, 0.0)
            lib.dJointSetHingeAxis(joint, 0.0, 0.0, 1.0)
            self._bodies.append(body)
            self._joints.append(joint)
            y -= self._lengths[i]
        self._joint_ids = (ctypes.c_int64 * n)(*self._joints)
        self._rot = (ctypes.c_double * 12)()
        self._q = np.zeros(n)
        self._qd = np.zeros(n)
        self.reset(np.zeros(n), np.zeros(n))

    def reset(self, q, qd) -> None:
        q = self._check_state("q [rad]", q)
        qd = self._check_state("qd [rad/s]", qd)
        lib, rot = self._lib, self._rot
        px = py = 0.0  # proximal joint position [m]
        vx = vy = 0.0  # its velocity [m/s]
        phi = w = 0.0
        for i, body in enumerate(self._bodies):
            phi += q[i]
            w += qd[i]
            s, c = math.sin(phi), math.cos(phi)
            ux, uy = s, -c  # the segment's direction
            rc, L = self._coms[i], self._lengths[i]
            rot[0], rot[1], rot[2], rot[3] = c, -s, 0.0, 0.0
            rot[4], rot[5], rot[6], rot[7] = s, c, 0.0, 0.0
            rot[8], rot[9], rot[10], rot[11] = 0.0, 0.0, 1.0, 0.0
            lib.dBodySetRotation(body, rot)
            lib.dBodySetPosition(body, px + rc * ux, py + rc * uy, 0.0)
            # v = v_joint + w x r, with w along z: w x (rx, ry) = (-w ry, w rx)
            lib.dBodySetLinearVel(body, vx - w * rc * uy, vy + w * rc * ux, 0.0)
            lib.dBodySetAngularVel(body, 0.0, 0.0, w)
            lib.dBodySetForce(body, 0.0, 0.0, 0.0)
            lib.dBodySetTorque(body, 0.0, 0.0, 0.0)
            px, py = px + L * ux, py + L * uy
            vx, vy = vx - w * L * uy, vy + w * L * ux
        self._q[:] = q
        self._qd[:] = qd
        self._read()

    def _read(self) -> None:
        """Read the hinges; unwrap each angle to the turn nearest the previous ``q``."""
        angle, rate = self._angle, self._rate
        q = self._q.tolist()
        for i, joint in enumerate(self._joints):
            a = angle(joint)
            q[i] = a + _TWO_PI * math.floor((q[i] - a) / _TWO_PI + 0.5)
        self._q[:] = q
        self._qd[:] = [rate(joint) for joint in self._joints]

    def step(self, tau) -> None:
        tau = v.array("tau [N m]", tau, (self.arm.n_joints,))
        add = self._add
        torque = (tau - self._damping * self._qd).tolist()
        for joint, t in zip(self._joints, torque, strict=True):
            add(joint, t)
        if self.stepper == "quick":
            self._lib.dRandSetSeed(_kernels.QUICK_SEED)  # as the compiled kernel does
        self._step_fn(self._world, self.dt)
        self._read()

    @property
    def thread_safe(self) -> bool:
        """False for the quick stepper: it draws from ODE's one global random generator."""
        return self.stepper == "world"

    def kernel(self) -> Kernel | None:
        """ODE's step in the compiled loop (see :mod:`tacitarm.engines.ode._kernels`).

        ``params`` are this engine's world and the address of its hinge joints,
        the damping [N m s/rad] and whether the quick stepper runs; the engine
        must stay alive during the run (the simulation holds it).
        """
        if not _kernels.available():  # pragma: no cover - platform dependent
            return None
        params = (
            int(self._world),
            int(ctypes.addressof(self._joint_ids)),
            self._damping,
            self.stepper == "quick",
        )
        return Kernel(_kernels.ode_step, params, scratch_rows=1)

    def sync(self, q, qd) -> None:
        """The compiled loop stepped this engine's own world: take its ``q``, ``qd``."""
        self._q[:] = self._check_state("q [rad]", q)
        self._qd[:] = self._check_state("qd [rad/s]", qd)

    @property
    def q(self) -> np.ndarray:
        return self._q.copy()

    @property
    def qd(self) -> np.ndarray:
        return self._qd.copy()

    def endpoint(self) -> np.ndarray:
        """Endpoint position [m] (x, y): ODE's last body's centre of mass plus the rest
        of the segment along the hand's absolute angle ``sum(q)``."""
        p = self._lib.dBodyGetPosition(self._bodies[-1])
        phi = float(np.sum(self._q))
        rest = self._lengths[-1] - self._coms[-1]
        return np.array([p[0] + rest * math.sin(phi), p[1] - rest * math.cos(phi)])


#: The engine's options, as a run table's ``engine_options`` names them (the keyword
#: arguments of :class:`OdeEngine`, checked by this schema wherever they are given).
OPTIONS = (
    Param(
        "stepper",
        "choice",
        default="world",
        choices=STEPPERS,
        doc="dWorldStep (direct solve) or dWorldQuickStep (iterative)",
    ),
    Param(
        "quick_iterations",
        "int",
        default=DEFAULT_QUICK_ITERATIONS,
        minimum=1,
        maximum=100_000,
        doc="iterations of dWorldQuickStep per step (stepper 'quick' only)",
    ),
    Param(
        "erp",
        "real",
        default=DEFAULT_ERP,
        minimum=0.0,
        maximum=1.0,
        doc="error reduction parameter: the share of a joint's error corrected per step",
    ),
    Param(
        "cfm",
        "real",
        default=DEFAULT_CFM,
        minimum=0.0,
        maximum=1.0,
        doc="constraint force mixing (0: rigid hinges; ODE's double-precision default 1e-10)",
    ),
    Param(
        "inertia",
        "choice",
        default="given",
        choices=INERTIAS,
        doc="segment inertia as given, or from capsule geometry with the given mass",
    ),
    Param(
        "capsule_radius_m",
        "real",
        "m",
        DEFAULT_CAPSULE_RADIUS,
        positive=True,
        maximum=1.0,
        doc="radius of the capsules of inertia 'geometry'",
    ),
)


def _summary(options) -> str:
    """A short phrase for what differs from ODE's defaults (``describe()`` of a run)."""
    defaults = {p.name: p.default for p in OPTIONS}
    parts = []
    for key, value in options.items():
        if value == defaults.get(key):
            continue
        if key == "capsule_radius_m" and options.get("inertia", "given") == "given":
            continue
        if key == "quick_iterations" and options.get("stepper", "world") == "world":
            continue
        parts.append(f"{key} {value:g}" if isinstance(value, float) else f"{key} {value}")
    return ", ".join(parts)


def _option_cost(options) -> float:
    """The step's cost relative to the world stepper's (``option_cost`` of the registration).

    Measured (two 20 s PD runs on one thread, compiled loop, the loaded 2-core
    development machine): dWorldStep 13.1 us a step, dWorldQuickStep at its 20
    iterations 34.4-34.8 us, so 2.6; other iteration counts are scaled linearly in
    the iterations (1 + 1.6 * iterations / 20: not measured).
    """
    if options.get("stepper", "world") != "quick":
        return 1.0
    return 1.0 + 1.6 * options.get("quick_iterations", DEFAULT_QUICK_ITERATIONS) / 20.0


# Step cost relative to the native semi-implicit Euler step, measured on 3 runs each of 20 s
# of the paper's PD task on one loaded 2-core machine, both in the compiled loop: native
# 0.21-0.44 us a step, ODE (dWorldStep) 11-13 us, so about 40. The plain-Python loop on ODE
# (a controller without a kernel) took 320-360 us a step. The quick stepper: _option_cost.
ENGINES.register(
    "ode",
    OdeEngine,
    params=OPTIONS,
    description="the Open Dynamics Engine (needs the ODE library: apt install libode8)",
    costs={"semi_implicit_euler": 40.0},
    option_cost=_option_cost,
    summary=_summary,
)
