"""The arm model: a planar serial chain of revolute joints in the vertical plane.

Conventions
-----------
* The base (shoulder) is at the origin; gravity points along ``-y``.
* ``theta[0]`` is the absolute angle of the first segment measured from the
  downward vertical; every other ``theta[i]`` is relative to segment ``i-1``.
  Counterclockwise is positive. The absolute angle of segment ``i`` is
  ``phi[i] = theta[0] + ... + theta[i]`` and its direction is
  ``(sin phi[i], -cos phi[i])``.
* A point load may sit at the endpoint (the tip of the last segment).

The model holds physical parameters only. Controllers never see it: they
receive observations (see :mod:`tacitarm.controllers`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from tacitarm import _validation as v

__all__ = ["ArmParams", "Segment"]


def _label(arm_segments: tuple[Segment, ...], i: int) -> str:
    name = arm_segments[i].name
    return f"segments[{i}] ({name!r})" if name else f"segments[{i}]"


def _fields(seg: Segment) -> str:
    return (
        f"mass [kg] = {seg.mass!r}, com [m] = {seg.com!r} (length {seg.length!r}), "
        f"inertia [kg m^2] = {seg.inertia!r}"
    )


def _moving_tip_completes(
    segs: tuple[Segment, ...], k: int, load: float
) -> tuple[list[str], bool] | None:
    """Can the chain from segment ``k`` on let its proximal joint move without moving mass?

    Returns None if it cannot; else the reasons, segment by segment, and whether
    the motion needs segments lined up (joint angles at 0 or 180 degrees).
    """
    steps: list[str] = []
    aligned = False
    for i in range(k, len(segs)):
        s = segs[i]
        if s.mass == 0.0:
            if s.inertia == 0.0:
                steps.append(f"{_label(segs, i)} has no mass and no inertia ({_fields(s)})")
                return steps, True
            steps.append(
                f"{_label(segs, i)} has no mass and moves along without turning ({_fields(s)})"
            )
            continue
        if s.inertia != 0.0 or s.com == 0.0:
            return None
        if s.com == s.length:
            steps.append(
                f"{_label(segs, i)} turns about its centre of mass at its distal joint "
                f"({_fields(s)})"
            )
            return steps, True
        aligned = True
        steps.append(f"{_label(segs, i)} turns about its centre of mass ({_fields(s)})")
    if load != 0.0:
        return None
    steps.append("the tip carries no load (load_mass [kg] = 0.0)")
    return steps, aligned


def _check_mass_matrix(arm: ArmParams) -> None:
    """Raise :class:`ParameterError` where ``M(q)`` is singular for some ``q``.

    See the Notes of :class:`ArmParams` for the walk this implements.
    """
    segs = arm.segments
    for j, s in enumerate(segs):
        if s.inertia != 0.0 or (s.mass != 0.0 and s.com != 0.0):
            continue  # segment j cannot turn about a fixed proximal joint without moving mass
        found = _moving_tip_completes(segs, j + 1, arm.load_mass)
        if found is None:
            continue
        rest, needs_line = found
        chain = "; ".join(rest)
        aligned = " (with the segments beyond lined up: joints at 0 or 180 degrees)" * needs_line
        fixes = [f"give {_label(segs, j)} an inertia > 0"]
        if s.mass != 0.0:
            fixes.append("a com > 0")
        if rest[-1].startswith("the tip"):
            fixes.append("put a load_mass > 0 at the tip")
        raise v.ParameterError(
            f"{_label(segs, j)} makes the mass matrix singular: with {_fields(s)} it can "
            f"turn about its proximal joint without moving any mass{aligned}, because "
            f"{chain}. To fix it, {' or '.join(fixes)}"
        )


@dataclass(frozen=True)
class Segment:
    """One rigid segment of the arm.

    Parameters
    ----------
    length : float
        Distance from the proximal to the distal joint [m], > 0.
    mass : float
        Segment mass [kg], >= 0 (a massless rod is allowed where it leaves
        the mass matrix positive definite, see :class:`ArmParams`).
    com : float
        Distance of the centre of mass from the proximal joint along the
        segment [m], in ``[0, length]``.
    inertia : float
        Moment of inertia about the centre of mass, for rotation in the
        plane of motion [kg m^2], >= 0.
    name : str
        Label used in tables and plots.

    Notes
    -----
    Each field is checked on its own here; combinations that make the arm's
    mass matrix singular (for example a last segment with no mass, no
    inertia and no load) are rejected by :class:`ArmParams`, which sees the
    whole chain.
    """

    length: float
    mass: float
    com: float
    inertia: float
    name: str = ""

    def __post_init__(self) -> None:
        label = f"segment {self.name!r}" if self.name else "segment"
        length = v.real(f"{label}.length [m]", self.length, positive=True)
        mass = v.real(f"{label}.mass [kg]", self.mass, nonnegative=True)
        com = v.real(f"{label}.com [m]", self.com, nonnegative=True)
        if com > length:
            raise v.ParameterError(
                f"{label}.com [m] must lie within the segment, in [0, {length!r}], got {com!r}"
            )
        inertia = v.real(f"{label}.inertia [kg m^2]", self.inertia, nonnegative=True)
        if not isinstance(self.name, str):
            raise v.ParameterError(f"{label}.name must be a string, got {self.name!r}")
        for key, val in (("length", length), ("mass", mass), ("com", com), ("inertia", inertia)):
            object.__setattr__(self, key, val)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Segment:
        """Build a segment from a mapping; unknown keys raise :class:`ParameterError`."""
        return v.from_mapping(cls, data)


@dataclass(frozen=True)
class ArmParams:
    """Physical parameters of a planar n-link arm in the vertical plane.

    Parameters
    ----------
    segments : sequence of Segment
        The segments from the base outwards; at least two.
    load_mass : float
        Point mass at the endpoint [kg], >= 0.
    gravity : float
        Gravitational acceleration along ``-y`` [m/s^2], >= 0.
    joint_names : sequence of str, optional
        One name per joint; defaults to ``joint1`` ... ``jointN``.
    damping : float or sequence of float
        Viscous friction of each joint [N m s/rad], >= 0 (a scalar: the same on
        every joint): the plant feels ``-damping_i * thetadot_i``. Default 0
        (the paper states none).
    armature : float or sequence of float
        Rotor inertia of each joint [kg m^2], >= 0: adds ``armature_i`` to the
        joint-space mass matrix's diagonal. Default 0.
    load_inertia : float
        Moment of inertia of the hand load about its own centre at the
        endpoint [kg m^2], >= 0: 0 is a point load; a solid sphere of mass m
        and radius r has ``0.4 m r^2``. Default 0.

    Raises
    ------
    ParameterError
        For a field out of range, and for a chain whose mass matrix ``M(q)``
        is singular at some posture ``q`` (see Notes); the message names the
        segment (index and name), the fields and their values.

    Notes
    -----
    ``M(q)`` is positive definite at ``q`` unless some joint motion moves no
    mass at all: every point mass (each segment's centre of mass, the load)
    at rest and every segment with inertia not turning. Walking the chain
    from the shoulder, such a motion must start at a segment ``j`` that can
    turn about its fixed proximal joint without moving mass: inertia 0 and
    its centre of mass on that joint (``com = 0``) or no mass. Its distal
    joint then moves, and every segment beyond must let it (with the joint
    angles at 0 or 180 degrees, so that the segments line up): a segment
    with mass turns about its centre of mass (needs inertia 0 and
    ``com > 0``; with ``com = length`` its distal joint comes to rest and the
    motion ends there), a massless segment with inertia translates, one with
    neither ends the motion; a moving tip must carry no load. The check
    follows exactly this walk (exact zeros, no tolerance), so it rejects
    precisely the chains that are singular for some ``q``: for example a
    last segment with mass, no inertia and ``com = 0`` and no load, or two
    point-mass-free segments in a row (inertia 0, ``com = 0`` then inertia 0,
    ``com = length``), singular only with the arm straight or folded. Zero
    inertia with a load beyond, or with the mass off the joint and a rigid
    segment beyond, is fine.
    """

    segments: tuple[Segment, ...]
    load_mass: float = 0.0
    gravity: float = 9.81
    joint_names: tuple[str, ...] = ()
    damping: Any = 0.0
    armature: Any = 0.0
    load_inertia: float = 0.0

    def __post_init__(self) -> None:
        segs = self.segments
        if isinstance(segs, Segment) or not isinstance(segs, Sequence):
            raise v.ParameterError(f"segments must be a sequence of Segment objects, got {segs!r}")
        segs = tuple(segs)
        if len(segs) < 2:
            raise v.ParameterError(f"segments must hold at least 2 segments, got {len(segs)}")
        for i, s in enumerate(segs):
            if not isinstance(s, Segment):
                raise v.ParameterError(f"segments[{i}] must be a Segment, got {s!r}")
        object.__setattr__(self, "segments", segs)
        object.__setattr__(
            self, "load_mass", v.real("load_mass [kg]", self.load_mass, nonnegative=True)
        )
        object.__setattr__(
            self, "gravity", v.real("gravity [m/s^2]", self.gravity, nonnegative=True)
        )
        names = tuple(self.joint_names) or tuple(f"joint{i + 1}" for i in range(len(segs)))
        if len(names) != len(segs) or not all(isinstance(x, str) for x in names):
            raise v.ParameterError(
                f"joint_names must hold {len(segs)} strings, got {self.joint_names!r}"
            )
        object.__setattr__(self, "joint_names", names)
        n = len(segs)
        object.__setattr__(self, "damping", v.diagonal("damping [N m s/rad]", self.damping, n))
        object.__setattr__(self, "armature", v.diagonal("armature [kg m^2]", self.armature, n))
        object.__setattr__(
            self,
            "load_inertia",
            v.real("load_inertia [kg m^2]", self.load_inertia, nonnegative=True),
        )
        _check_mass_matrix(self)

    # --- derived, read-only views -------------------------------------------------
    @property
    def n_joints(self) -> int:
        """Number of joints (and segments)."""
        return len(self.segments)

    @property
    def lengths(self) -> np.ndarray:
        """Segment lengths [m], shape ``(n,)``."""
        return np.array([s.length for s in self.segments])

    @property
    def masses(self) -> np.ndarray:
        """Segment masses [kg], shape ``(n,)``."""
        return np.array([s.mass for s in self.segments])

    @property
    def coms(self) -> np.ndarray:
        """Centre-of-mass distances from the proximal joints [m], shape ``(n,)``."""
        return np.array([s.com for s in self.segments])

    @property
    def inertias(self) -> np.ndarray:
        """Inertias about the centres of mass [kg m^2], shape ``(n,)``."""
        return np.array([s.inertia for s in self.segments])

    @property
    def reach(self) -> float:
        """Largest distance from the base the endpoint can reach [m]."""
        return float(self.lengths.sum())

    @property
    def total_mass(self) -> float:
        """Mass of the segments plus the load [kg]."""
        return float(self.masses.sum() + self.load_mass)

    # --- modified copies ------------------------------------------------------------
    def scaled(self, factor: float, *, include_load: bool = True) -> ArmParams:
        """Return a copy with masses and inertias (and, by default, the load) scaled.

        Parameters
        ----------
        factor : float
            Multiplier on every segment mass [kg] and inertia [kg m^2], > 0, and
            on the joints' armature [kg m^2] (damping is not scaled). The paper
            uses 0.3.
        include_load : bool
            Scale the endpoint load too (the paper does).

        Notes
        -----
        Lengths and centres of mass are unchanged (a uniform change of
        density). With the load scaled too and gravity unchanged, ``M(q)``,
        the velocity terms and ``g(q)`` all scale by ``factor``: the scaled
        arm under a torque ``tau`` [N m] moves exactly as this arm under
        ``tau / factor`` (see the ``mass_scale`` of
        :func:`tacitarm.arm.anthropometry.de_leva_arm`).
        """
        f = v.real("factor", factor, positive=True)
        segs = tuple(
            dataclasses.replace(s, mass=s.mass * f, inertia=s.inertia * f) for s in self.segments
        )
        load = self.load_mass * f if include_load else self.load_mass
        load_inertia = self.load_inertia * f if include_load else self.load_inertia
        return dataclasses.replace(
            self,
            segments=segs,
            load_mass=load,
            load_inertia=load_inertia,
            armature=tuple(a * f for a in self.armature),
        )

    def with_load(self, load_mass: float) -> ArmParams:
        """Return a copy with the endpoint load set to ``load_mass`` [kg]."""
        return dataclasses.replace(self, load_mass=load_mass)

    # --- serialisation --------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Return the parameters as plain JSON-ready values."""
        return v.to_mapping(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ArmParams:
        """Build from :meth:`to_dict` output; unknown keys raise :class:`ParameterError`."""
        return v.from_mapping(
            cls,
            data,
            nested={
                "segments": lambda segs: tuple(Segment.from_dict(s) for s in segs),
                "joint_names": tuple,
                "damping": tuple,
                "armature": tuple,
            },
        )
