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
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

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


def de_leva_arm(
    body_mass: float,
    lengths: Sequence[float] | None = None,
    *,
    sex: str = "male",
    axis: str = "sagittal",
    com: str = "de_leva",
    mass_scale: float = 1.0,
    load_mass: float = 0.0,
    gravity: float = 9.81,
) -> ArmParams:
    """Build a three-segment arm (upper arm, forearm, hand) from body mass.

    Parameters
    ----------
    body_mass : float
        Body mass of the subject [kg], > 0.
    lengths : sequence of 3 float, optional
        Upper arm, forearm and hand lengths [m]; De Leva's means by default.
    sex : {"male", "female"}
        Which of De Leva's tables to use.
    axis : {"sagittal", "transverse", "longitudinal"}
        Which radius of gyration gives the in-plane inertia.
    com : {"de_leva", "mid"}
        Centre of mass at De Leva's ratio or at mid-segment.
    mass_scale : float
        Factor on segment masses [kg], inertias [kg m^2] and the load [kg] (the
        paper uses 0.3).
    load_mass : float
        Endpoint load before scaling [kg].
    gravity : float
        Gravitational acceleration [m/s^2].

    Returns
    -------
    ArmParams
    """
    sex = v.choice("sex", sex, tuple(DE_LEVA))
    axis = v.choice("axis", axis, AXES)
    com = v.choice("com", com, ("de_leva", "mid"))
    bm = v.real("body_mass [kg]", body_mass, positive=True)
    table = DE_LEVA[sex]
    if lengths is None:
        lens = tuple(table[name].mean_length for name in SEGMENT_NAMES)
    else:
        lens = v.vector("lengths [m]", lengths, length=3, positive=True)
    segments = []
    for name, length in zip(SEGMENT_NAMES, lens, strict=True):
        r = table[name]
        mass = r.mass_fraction * bm
        radius = r.gyration(axis) * length
        c = r.com_ratio * length if com == "de_leva" else 0.5 * length
        segments.append(Segment(length, mass, c, mass * radius**2, name))
    arm = ArmParams(
        tuple(segments),
        load_mass=load_mass,
        gravity=gravity,
        joint_names=("shoulder", "elbow", "wrist"),
    )
    return arm.scaled(mass_scale) if mass_scale != 1.0 else arm
