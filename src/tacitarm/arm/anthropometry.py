"""Segment parameters after De Leva (1996).

De Leva, P. (1996). Adjustments to Zatsiorsky-Seluyanov's segment inertia
parameters. J. Biomech. 29, 1223-1230, Table 4 (the upper limb rows).

Lengths run shoulder joint centre -> elbow joint centre (upper arm), elbow
-> wrist joint centre (forearm) and wrist joint centre -> third metacarpale
(hand). Mass is a fraction of body mass; the centre of mass is a fraction of
the segment length from the proximal joint; radii of gyration are fractions
of the segment length about three axes. For motion in the sagittal plane the
paper used the column De Leva labels "sagittal" (it reproduces the paper's
inertias to four digits), which is therefore the default here.

Arms of any number of links
---------------------------
:func:`de_leva_arm` builds ``n >= 2`` links that always cover the same
anatomical limb, shoulder to third metacarpale, so that the total mass, the
centre of mass and the inertia of the whole limb held straight do not depend
on ``n``:

* ``n = 3``: upper arm, forearm, hand, exactly De Leva's segments.
* ``n = 2``: the upper arm, then the forearm and hand as one rigid link (the
  usual shoulder-elbow model): masses added, centre of mass mass-weighted,
  inertia by the parallel-axis theorem.
* ``n > 3``: De Leva's three segments are cut into equal-length pieces, one
  more cut at a time in the currently longest piece (so ``n = 4`` halves the
  upper arm, ``n = 5`` also the forearm, ``n = 6`` cuts the upper arm in
  three). A piece's mass, centre of mass and inertia are integrals over it of
  a mass model of its segment that reproduces De Leva's mass, centre of mass
  and radius of gyration exactly: along the axis, a density that is constant
  on each side of the centre of mass (``m (L - c) / L`` of the mass on
  ``[0, c]``, ``m c / L`` on ``[c, L]``, which puts the centre of mass at
  ``c`` for any ``0 < c < L``), plus the part of the mass needed at the centre
  of mass where De Leva's inertia is below this density's axial inertia
  ``m c (L - c) / 3``, plus, where it is above, a spread across the axis that
  is the same for every unit of mass (the rest of the inertia). Every piece
  has positive mass and inertia, and the pieces joined rigidly give back the
  segment.

Every link's mass is thus a share of De Leva's segment mass (fraction times
body mass); lengths, centres of mass and radii of gyration scale with the
segment lengths given.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tacitarm import _validation as v
from tacitarm.arm.model import ArmParams, Segment

__all__ = ["DE_LEVA", "SegmentRatios", "de_leva_arm"]


@dataclass(frozen=True)
class SegmentRatios:
    """De Leva's ratios for one segment.

    Parameters
    ----------
    mass_fraction : float
        Segment mass over body mass [-].
    com_ratio : float
        Centre-of-mass distance from the proximal joint over segment length [-].
    r_sagittal, r_transverse, r_longitudinal : float
        Radius of gyration over segment length about De Leva's three axes [-].
    mean_length : float
        De Leva's mean segment length for the reference subject [m].
    """

    mass_fraction: float
    com_ratio: float
    r_sagittal: float
    r_transverse: float
    r_longitudinal: float
    mean_length: float

    def gyration(self, axis: str) -> float:
        """Radius of gyration over length about ``axis`` [-]."""
        v.choice("axis", axis, AXES)
        return {
            "sagittal": self.r_sagittal,
            "transverse": self.r_transverse,
            "longitudinal": self.r_longitudinal,
        }[axis]


AXES = ("sagittal", "transverse", "longitudinal")
SEGMENT_NAMES = ("upper_arm", "forearm", "hand")
JOINT_NAMES = ("shoulder", "elbow", "wrist")

#: De Leva (1996), Table 4, upper limb; mean body masses 73.0 kg (male), 61.9 kg (female).
DE_LEVA: dict[str, dict[str, SegmentRatios]] = {
    "male": {
        "upper_arm": SegmentRatios(0.0271, 0.5772, 0.285, 0.269, 0.158, 0.2817),
        "forearm": SegmentRatios(0.0162, 0.4574, 0.276, 0.265, 0.121, 0.2689),
        "hand": SegmentRatios(0.0061, 0.7900, 0.628, 0.513, 0.401, 0.0862),
    },
    "female": {
        "upper_arm": SegmentRatios(0.0255, 0.5754, 0.278, 0.260, 0.148, 0.2751),
        "forearm": SegmentRatios(0.0138, 0.4559, 0.261, 0.257, 0.094, 0.2643),
        "hand": SegmentRatios(0.0056, 0.7474, 0.531, 0.454, 0.335, 0.0780),
    },
}
DE_LEVA_BODY_MASS = {"male": 73.0, "female": 61.9}


def link_counts(n_links: int) -> tuple[int, ...]:
    """How many links of an ``n_links`` arm fall on De Leva's upper arm, forearm and hand.

    ``(1, 1, 1)`` for 3 links, ``(1, 2)`` for 2 (the second link is forearm and
    hand together); beyond 3, each further link cuts the longest piece of
    De Leva's mean male segment lengths (``(2, 1, 1)``, ``(2, 2, 1)``,
    ``(3, 2, 1)``, ...). For 2 links the second number counts segments, not
    pieces.

    Parameters
    ----------
    n_links : int
        Number of links, >= 2.

    Returns
    -------
    tuple of int
        For ``n_links >= 3``, the pieces per segment (summing to ``n_links``);
        for 2, ``(1, 2)``.
    """
    n = v.integer("n_links", n_links, minimum=2)
    if n == 2:
        return (1, 2)
    means = [DE_LEVA["male"][name].mean_length for name in SEGMENT_NAMES]
    counts = [1, 1, 1]
    for _ in range(n - 3):
        j = max(range(3), key=lambda i: (means[i] / counts[i], -i))
        counts[j] += 1
    return tuple(counts)


@dataclass(frozen=True)
class _MassModel:
    """One De Leva segment as a mass distribution along ``[0, length]`` (see the module doc)."""

    length: float
    mass: float
    com: float
    inertia: float

    def parts(self) -> tuple[float, float, float, float]:
        """Densities below/above the com [kg/m], point mass at it [kg], transverse k^2 [m^2]."""
        L, m, c, inertia = self.length, self.mass, self.com, self.inertia
        axial = m * c * (L - c) / 3.0
        point = m * max(0.0, 1.0 - inertia / axial)
        spread = m - point
        k2 = (inertia - spread * c * (L - c) / 3.0) / m
        return spread * (L - c) / (L * c), spread * c / (L * (L - c)), point, max(k2, 0.0)

    def moments(self, a: float, b: float, origin: float) -> tuple[float, float, float]:
        """Mass [kg], first [kg m] and second [kg m^2] moments of ``[a, b)`` about ``origin``.

        The second moment includes the spread across the axis.
        """
        rho_lo, rho_hi, point, k2 = self.parts()
        c = self.com
        m0 = m1 = m2 = 0.0
        for lo, hi, rho in ((a, min(b, c), rho_lo), (max(a, c), b, rho_hi)):
            if hi > lo:
                x0, x1 = lo - origin, hi - origin
                m0 += rho * (x1 - x0)
                m1 += rho * (x1**2 - x0**2) / 2.0
                m2 += rho * (x1**3 - x0**3) / 3.0
        if a <= c < b:
            m0 += point
            m1 += point * (c - origin)
            m2 += point * (c - origin) ** 2
        return m0, m1, m2 + k2 * m0


def de_leva_arm(
    body_mass: float,
    lengths: Sequence[float] | None = None,
    *,
    n_links: int | None = None,
    sex: str = "male",
    axis: str = "sagittal",
    com: str = "de_leva",
    mass_scale: float = 1.0,
    load_mass: float = 0.0,
    gravity: float = 9.81,
) -> ArmParams:
    """Build an arm of ``n >= 2`` links from body mass after De Leva (1996).

    Three links (the default) are De Leva's upper arm, forearm and hand. Other
    numbers of links cover the same limb: two join forearm and hand into one
    rigid link, more than three cut De Leva's segments into pieces (see the
    module docstring for how, and :func:`link_counts` for which segment gets
    how many pieces).

    Parameters
    ----------
    body_mass : float
        Body mass of the subject [kg], > 0.
    lengths : sequence of float, optional
        Link lengths [m], from the shoulder out; their number sets ``n``. By
        default De Leva's mean segment lengths, cut into equal pieces. For
        ``n = 3`` they are the upper arm, forearm and hand. For ``n = 2`` the
        second is forearm plus hand, divided between them in the proportion
        of De Leva's means. For ``n > 3`` consecutive links belong to the
        upper arm, forearm and hand as :func:`link_counts` says, and each
        segment's length is the sum of its links'.
    n_links : int, optional
        Number of links, >= 2, where ``lengths`` is not given (default 3).
        Given with ``lengths``, it must equal ``len(lengths)``.
    sex : {"male", "female"}
        Which of De Leva's tables to use.
    axis : {"sagittal", "transverse", "longitudinal"}
        Which radius of gyration gives the in-plane inertia.
    com : {"de_leva", "mid"}
        Centre of mass of each De Leva segment at De Leva's ratio or at
        mid-segment.
    mass_scale : float
        Factor on every segment mass [kg] and inertia [kg m^2] and on the load
        [kg], > 0 (see :meth:`ArmParams.scaled`). Lengths and centres of mass
        are unchanged, so this is a uniform change of density: every radius
        of gyration stays as it was. The paper (section 2.4) simulates "the
        30 % value of the above mass parameters both for arm segments and
        load ... to achieve faster convergence of the learning within 60 s";
        its "above parameters" are the lengths, inertias and masses, and it
        goes on to speak of "the allocated mass and inertial parameters", so
        the inertias are scaled too, here as in
        :func:`tacitarm.paper.setup.paper_arm` (``mass_scale=0.3``).
        With gravity unchanged, scaling masses, inertias and load by ``f``
        scales ``M(q)``, the velocity terms and ``g(q)`` all by ``f``: the
        scaled arm under torque ``tau`` moves exactly as the full arm under
        ``tau / f``. A controller with fixed gains therefore acts ``1 / f``
        times as strongly (for eqs. 1 and 2: like ``k``, ``A`` and ``B``
        divided by ``f`` with the same ``C``), and the energies are ``f``
        times those of that stiffer controller on the full arm.
    load_mass : float
        Endpoint load before scaling [kg], >= 0.
    gravity : float
        Gravitational acceleration [m/s^2], >= 0.

    Returns
    -------
    ArmParams
        Segments named ``upper_arm``, ``forearm``, ``hand`` (``forearm_hand``
        for the joined link, ``upper_arm_1``, ``upper_arm_2``, ... for pieces);
        joints ``shoulder``, ``elbow``, ``wrist`` at the anatomical joints and
        ``upper_arm_2``, ... (the name of the piece that starts there) between.

    Raises
    ------
    ParameterError
        For a bad value, naming it.
    """
    sex = v.choice("sex", sex, tuple(DE_LEVA))
    axis = v.choice("axis", axis, AXES)
    com = v.choice("com", com, ("de_leva", "mid"))
    bm = v.real("body_mass [kg]", body_mass, positive=True)
    table = DE_LEVA[sex]
    if lengths is None:
        n = 3 if n_links is None else v.integer("n_links", n_links, minimum=2)
    else:
        lens = v.vector("lengths [m]", lengths, positive=True)
        if len(lens) < 2:
            raise v.ParameterError(
                f"lengths [m] must hold at least 2 link lengths, got {len(lens)}"
            )
        n = len(lens)
        if n_links is not None and v.integer("n_links", n_links, minimum=2) != n:
            raise v.ParameterError(
                f"n_links must equal len(lengths) = {n} when both are given, got {n_links!r}"
            )
    counts = link_counts(n)
    means = [table[name].mean_length for name in SEGMENT_NAMES]
    # anatomical segment lengths and the link cut points along the limb
    if lengths is None:
        seg_lens = means
        pieces = (
            [] if n == 2 else [L / k for L, k in zip(means, counts, strict=True) for _ in range(k)]
        )
        link_lens = [means[0], means[1] + means[2]] if n == 2 else pieces
    elif n == 2:
        split = means[1] / (means[1] + means[2])
        seg_lens = [lens[0], lens[1] * split, lens[1] * (1.0 - split)]
        link_lens = list(lens)
    else:
        link_lens = list(lens)
        ends = np.cumsum(counts)
        seg_lens = [float(sum(lens[e - k : e])) for e, k in zip(ends, counts, strict=True)]
    models = []
    for name, L in zip(SEGMENT_NAMES, seg_lens, strict=True):
        r = table[name]
        mass = r.mass_fraction * bm
        radius = r.gyration(axis) * L
        c = r.com_ratio * L if com == "de_leva" else 0.5 * L
        models.append(_MassModel(L, mass, c, mass * radius**2))
    seg_start = np.concatenate([[0.0], np.cumsum(seg_lens)])
    link_start = np.concatenate([[0.0], np.cumsum(link_lens)])
    # a cut that falls on an anatomical joint lies exactly on it (no slivers from rounding)
    for i, x in enumerate(link_start):
        j = int(np.argmin(np.abs(seg_start - x)))
        if abs(seg_start[j] - x) <= 1e-12 * seg_start[-1]:
            link_start[i] = seg_start[j]
    if n == 3:
        segments = [
            Segment(mm.length, mm.mass, mm.com, mm.inertia, name)
            for mm, name in zip(models, SEGMENT_NAMES, strict=True)
        ]
        joint_names = JOINT_NAMES
    else:
        owners = [0, 1] if n == 2 else [j for j, k in enumerate(counts) for _ in range(k)]
        segments, joint_names = [], []
        for i in range(n):
            a, b = float(link_start[i]), float(link_start[i + 1])
            m0 = m1 = m2 = 0.0
            for j, mm in enumerate(models):
                lo, hi = max(a, seg_start[j]), min(b, seg_start[j + 1])
                if hi > lo:
                    d0, d1, d2 = mm.moments(lo - seg_start[j], hi - seg_start[j], a - seg_start[j])
                    m0, m1, m2 = m0 + d0, m1 + d1, m2 + d2
            c = m1 / m0
            inertia = m2 - m0 * c**2
            j = owners[i]
            whole = models[j]
            if (a, b) == (seg_start[j], seg_start[j + 1]):  # an uncut segment: De Leva's own
                m0, c, inertia = whole.mass, whole.com, whole.inertia
            k = counts[j] if n > 2 else 1
            first = i == 0 or owners[i - 1] != j
            piece = 1 + i - owners.index(j)
            if n == 2 and i == 1:
                name, joint = "forearm_hand", "elbow"
            elif k == 1:
                name, joint = SEGMENT_NAMES[j], JOINT_NAMES[j]
            else:
                name = f"{SEGMENT_NAMES[j]}_{piece}"
                joint = JOINT_NAMES[j] if first else name
            segments.append(Segment(b - a, m0, min(max(c, 0.0), b - a), inertia, name))
            joint_names.append(joint)
    arm = ArmParams(
        tuple(segments),
        load_mass=load_mass,
        gravity=gravity,
        joint_names=tuple(joint_names),
    )
    return arm.scaled(mass_scale) if mass_scale != 1.0 else arm
