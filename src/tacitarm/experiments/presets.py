"""The paper's presets: arm, gains, start posture, task and named scenarios."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from tacitarm import _validation as v
from tacitarm.arm.anthropometry import DE_LEVA
from tacitarm.arm.model import ArmParams, Segment
from tacitarm.controllers.feedback import (
    FeedbackController,
    TacitLearningController,
    TaskSpaceController,
    TaskSpaceGains,
)
from tacitarm.tasks.line import LineTask, multidirectional

__all__ = [
    "CONTROLLER_NAMES",
    "PAPER_DURATION",
    "START_POSTURE",
    "Scenario",
    "make_controller",
    "paper_arm",
    "paper_gains",
    "paper_task",
    "scenario",
    "scenario_names",
]

#: Section 2.4: lengths [m], masses [kg] and inertias [kg m^2] of upper arm, forearm, hand.
PAPER_LENGTHS = (0.282, 0.269, 0.086)
PAPER_MASSES = (1.978, 1.183, 0.445)
PAPER_INERTIAS = (0.01275, 0.006516, 0.001305)
#: The paper simulates 30 % of these masses, inertias and the load.
PAPER_MASS_SCALE = 0.3
#: Start posture and neutral posture (0, 90, 0) degrees [rad].
START_POSTURE = (0.0, math.pi / 2, 0.0)
#: Length of the paper's runs [s].
PAPER_DURATION = 70.0
PAPER_LOADS = (0.0, 0.5)
COM_CHOICES = ("de_leva", "mid")
CONTROLLER_NAMES = ("pd", "tacit", "high_gain_pd")
_SEG_NAMES = ("upper_arm", "forearm", "hand")


def paper_arm(load_kg: float = 0.0, *, com: str = "de_leva", mass_scale: float = 0.3) -> ArmParams:
    """The paper's arm (section 2.4) with ``load_kg`` [kg] at the hand, before scaling.

    Parameters
    ----------
    load_kg : float
        Hand load as the paper states it [kg] (0 or 0.5); scaled like the arm.
    com : {"de_leva", "mid"}
        The paper gives no centres of mass: De Leva's ratios (default) or mid-segment.
    mass_scale : float
        Factor on masses, inertias and load (the paper: 0.3).
    """
    com = v.choice("com", com, COM_CHOICES)
    segs = []
    for name, L, m, inertia in zip(
        _SEG_NAMES, PAPER_LENGTHS, PAPER_MASSES, PAPER_INERTIAS, strict=True
    ):
        ratio = DE_LEVA["male"][name].com_ratio if com == "de_leva" else 0.5
        segs.append(Segment(L, m, ratio * L, inertia, name))
    arm = ArmParams(
        tuple(segs), load_mass=load_kg, gravity=9.81, joint_names=("shoulder", "elbow", "wrist")
    )
    return arm.scaled(mass_scale)


def paper_gains(k_factor: float = 1.0) -> TaskSpaceGains:
    """Eq. 4: k = 20 N/m (times ``k_factor``), A = diag(0, 0, 0.05), B = 0.01, C = 0.15."""
    f = v.real("k_factor", k_factor, positive=True)
    return TaskSpaceGains(neutral=START_POSTURE, k=20.0 * f, A=(0.0, 0.0, 0.05), B=0.01, C=0.15)


def paper_task() -> LineTask:
    """Eq. 3: p1 = (0.25, -0.5) m, p2 = (0.35, -0.1) m, f = 0.5 Hz."""
    return LineTask(p1=(0.25, -0.5), p2=(0.35, -0.1), frequency=0.5, name="vertical")


def make_controller(name: str) -> TaskSpaceController:
    """``"pd"`` (eq. 1), ``"tacit"`` (eq. 2) or ``"high_gain_pd"`` (eq. 1 with 4 k)."""
    name = v.choice("controller", name, CONTROLLER_NAMES)
    if name == "pd":
        return FeedbackController(paper_gains())
    if name == "tacit":
        return TacitLearningController(paper_gains())
    return FeedbackController(paper_gains(k_factor=4.0))


@dataclass(frozen=True)
class Scenario:
    """A named, reproducible experiment of the paper.

    Attributes
    ----------
    name : str
        Registry name, e.g. ``"tacit-0.5kg"``.
    arm : ArmParams
    controller : str
        One of :data:`CONTROLLER_NAMES`.
    task : LineTask
    q0 : tuple of float
        Start posture [rad].
    duration : float
        [s].
    tags : tuple of str
    """

    name: str
    arm: ArmParams
    controller: str
    task: LineTask
    q0: tuple[float, ...] = START_POSTURE
    duration: float = PAPER_DURATION
    tags: tuple[str, ...] = field(default_factory=tuple)

    def run(self, **settings):
        """Simulate the scenario; keyword arguments go to :func:`tacitarm.simulate`."""
        from tacitarm.simulation.simulate import simulate

        settings.setdefault("duration", self.duration)
        return simulate(
            self.arm,
            make_controller(self.controller),
            self.task,
            self.q0,
            meta={"scenario": self.name, "controller_name": self.controller},
            **settings,
        )


def _load_label(load: float) -> str:
    return f"{load:g}kg"


def _registry() -> dict[str, Callable[[str], Scenario]]:
    reg: dict[str, Callable[[str], Scenario]] = {}
    for ctrl in CONTROLLER_NAMES:
        for load in PAPER_LOADS:
            name = f"{ctrl}-{_load_label(load)}"
            reg[name] = lambda com, c=ctrl, ld=load, nm=name: Scenario(
                nm, paper_arm(ld, com=com), c, paper_task(), tags=("table1",)
            )
    for i, task in enumerate(multidirectional(paper_task())):
        for ctrl in ("pd", "tacit"):
            name = f"{ctrl}-direction{i + 1}"
            reg[name] = lambda com, c=ctrl, t=task, nm=name: Scenario(
                nm, paper_arm(0.0, com=com), c, t, tags=("multidirectional",)
            )
    return reg


def scenario_names(tag: str | None = None) -> tuple[str, ...]:
    """Names of the registered scenarios, optionally only those with ``tag``."""
    reg = _registry()
    return tuple(n for n in reg if tag is None or tag in reg[n]("de_leva").tags)


def scenario(name: str, *, com: str = "de_leva") -> Scenario:
    """The registered scenario ``name`` (see :func:`scenario_names`)."""
    reg = _registry()
    v.choice("scenario", name, tuple(reg))
    return reg[name](v.choice("com", com, COM_CHOICES))
