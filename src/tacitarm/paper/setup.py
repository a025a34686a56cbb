"""The paper's presets: arm, gains, start posture, task and named scenarios."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from tacitarm import _validation as v
from tacitarm._registry import Param
from tacitarm.arm.anthropometry import DE_LEVA
from tacitarm.arm.model import ArmParams, Segment
from tacitarm.controllers.base import CONTROLLERS
from tacitarm.controllers.feedback import (
    FeedbackController,
    TacitLearningController,
    TaskSpaceController,
    TaskSpaceGains,
)
from tacitarm.simulation.simulate import simulate
from tacitarm.tasks.line import LineTask, multidirectional

__all__ = [
    "CONTROLLER_NAMES",
    "PAPER_DURATION",
    "START_POSTURE",
    "Scenario",
    "controller_gains",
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


def controller_gains(name: str) -> TaskSpaceGains:
    """The paper's gains of controller ``name``: eq. 4, with 4 k for ``"high_gain_pd"``."""
    name = v.choice("controller", name, CONTROLLER_NAMES)
    return paper_gains(k_factor=4.0 if name == "high_gain_pd" else 1.0)


def make_controller(name: str, gains: TaskSpaceGains | None = None) -> TaskSpaceController:
    """``"pd"`` (eq. 1), ``"tacit"`` (eq. 2) or ``"high_gain_pd"`` (eq. 1 with 4 k).

    Parameters
    ----------
    name : str
        One of :data:`CONTROLLER_NAMES`.
    gains : TaskSpaceGains, optional
        Gains to use instead of the paper's (:func:`controller_gains`).
    """
    name = v.choice("controller", name, CONTROLLER_NAMES)
    if gains is None:
        gains = controller_gains(name)
    elif not isinstance(gains, TaskSpaceGains):
        raise v.ParameterError(f"gains must be a TaskSpaceGains or None, got {gains!r}")
    if name == "tacit":
        return TacitLearningController(gains)
    return FeedbackController(gains)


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
    load_kg : float
        Hand load as the paper states it [kg] (``arm`` carries 0.3 times it).
    com : str
        Centres of mass of ``arm``: ``"de_leva"`` or ``"mid"``.
    gains : TaskSpaceGains, optional
        Gains instead of the controller's paper gains.
    """

    name: str
    arm: ArmParams
    controller: str
    task: LineTask
    q0: tuple[float, ...] = START_POSTURE
    duration: float = PAPER_DURATION
    tags: tuple[str, ...] = field(default_factory=tuple)
    load_kg: float = 0.0
    com: str = "de_leva"
    gains: TaskSpaceGains | None = None

    @property
    def controller_gains(self) -> TaskSpaceGains:
        """The gains the controller runs with (the paper's unless overridden)."""
        return controller_gains(self.controller) if self.gains is None else self.gains

    def run(self, **settings):
        """Simulate the scenario; keyword arguments go to :func:`tacitarm.simulate`."""

        settings.setdefault("duration", self.duration)
        return simulate(
            self.arm,
            make_controller(self.controller, self.gains),
            self.task,
            self.q0,
            meta={"scenario": self.name, "controller_name": self.controller},
            **settings,
        )

    def with_changes(
        self,
        *,
        controller: str | None = None,
        load_kg: float | None = None,
        k: float | None = None,
        C: float | None = None,
        tilt_deg: float | None = None,
        duration: float | None = None,
    ) -> Scenario:
        """A copy with some settings replaced; ``None`` keeps the scenario's.

        Parameters
        ----------
        controller : str, optional
            One of :data:`CONTROLLER_NAMES`; takes that controller's paper gains.
        load_kg : float, optional
            Hand load as the paper states it [kg], >= 0 (scaled by 0.3 like the arm).
        k : float, optional
            Task-space stiffness k [N/m], > 0 (the paper: 20, or 80 for high-gain PD).
        C : float, optional
            Integration gain C [1/s] of tacit learning, > 0 (the paper: 0.15 on every joint);
            only for ``controller="tacit"``.
        tilt_deg : float, optional
            Tilt of the line about its midpoint [degrees], counterclockwise, replacing
            the scenario's.
        duration : float, optional
            Simulated time [s], > 0.
        """
        changes: dict = {}
        labels = []
        ctrl = self.controller
        gains = self.gains
        if controller is not None:
            ctrl = v.choice("controller", controller, CONTROLLER_NAMES)
            if ctrl != self.controller:
                gains = None
            changes["controller"] = ctrl
            labels.append(f"controller {ctrl}")
        if load_kg is not None:
            load = v.real("load [kg]", load_kg, nonnegative=True)
            changes["arm"] = paper_arm(load, com=self.com)
            changes["load_kg"] = load
            labels.append(f"load {load:g} kg")
        if k is not None:
            k = v.real("k [N/m]", k, positive=True)
            gains = (controller_gains(ctrl) if gains is None else gains).replace(k=k)
            labels.append(f"k {k:g} N/m")
        if C is not None:
            C = v.real("C [1/s]", C, positive=True)
            if ctrl != "tacit":
                raise v.ParameterError(
                    f"C [1/s] is the gain of tacit learning's integral; controller {ctrl!r} "
                    f"does not use it (C only with controller 'tacit'), got C = {C!r}"
                )
            gains = (controller_gains(ctrl) if gains is None else gains).replace(C=C)
            labels.append(f"C {C:g} 1/s")
        if tilt_deg is not None:
            tilt = v.real("tilt [degrees]", tilt_deg)
            changes["task"] = dataclasses.replace(self.task, tilt=math.radians(tilt))
            labels.append(f"tilt {tilt:g} deg")
        if duration is not None:
            changes["duration"] = v.real("duration [s]", duration, positive=True)
            labels.append(f"{changes['duration']:g} s")
        if not labels:
            return self
        changes["gains"] = gains
        changes["name"] = f"{self.name} ({', '.join(labels)})"
        return dataclasses.replace(self, **changes)

    def to_table(self) -> dict[str, Any]:
        """The scenario as an experiment file's ``[run]`` table (what :class:`tacitarm.RunSpec`
        takes): the same run, bit for bit, with ``record = "full"`` and the scenario's
        name in ``labels``.

        Raises
        ------
        ParameterError
            When the scenario's arm is not the paper's arm at its load (a table
            names the arm by its recipe).
        """
        if self.arm != paper_arm(self.load_kg, com=self.com):
            raise v.ParameterError(
                f"scenario {self.name!r} has an arm other than the paper's at "
                f"{self.load_kg:g} kg; a run table names the paper's arm by its load and "
                "centres of mass"
            )
        g = self.controller_gains
        t = self.task
        deg = [math.degrees(x) for x in g.neutral]
        return {
            "arm": "paper",
            "com": self.com,
            "mass_scale": PAPER_MASS_SCALE,
            "load_kg": float(self.load_kg),
            "controller": self.controller,
            "gains": {
                "k": g.k,
                "A": list(g.A),
                "B": list(g.B),
                "C": list(g.C),
                "neutral_deg": deg,
            },
            "task": {
                "kind": "line",
                "p1": list(t.p1),
                "p2": list(t.p2),
                "frequency_hz": t.frequency,
                "tilt_deg": math.degrees(t.tilt),
                "phase_deg": math.degrees(t.phase),
            },
            "q0_deg": [math.degrees(x) for x in self.q0],
            "duration_s": float(self.duration),
            "record": "full",
            "labels": {"scenario": self.name},
        }


def _load_label(load: float) -> str:
    return f"{load:g}kg"


def _registry() -> dict[str, Callable[[str], Scenario]]:
    reg: dict[str, Callable[[str], Scenario]] = {}
    for ctrl in CONTROLLER_NAMES:
        for load in PAPER_LOADS:
            name = f"{ctrl}-{_load_label(load)}"
            reg[name] = lambda com, c=ctrl, ld=load, nm=name: Scenario(
                nm, paper_arm(ld, com=com), c, paper_task(), tags=("table1",), load_kg=ld, com=com
            )
    for i, task in enumerate(multidirectional(paper_task())):
        for ctrl in ("pd", "tacit"):
            name = f"{ctrl}-direction{i + 1}"
            reg[name] = lambda com, c=ctrl, t=task, nm=name: Scenario(
                nm, paper_arm(0.0, com=com), c, t, tags=("multidirectional",), com=com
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


# --- the paper's controllers, as experiment files and the command line name them ----------
def posture_deg(n: int) -> list[float]:
    """The start and neutral posture (0, 90, 0, ...) [deg] for ``n`` joints."""
    deg = [math.degrees(x) for x in START_POSTURE]
    return deg[:n] if n <= len(deg) else deg + [0.0] * (n - len(deg))


def _gains_params(k: float) -> tuple[Param, ...]:
    """Eq. 4's gains as a parameter schema, for an arm of any number of joints.

    The paper's A stiffens only the wrist: on ``n`` joints the last joint gets it.
    """
    g = paper_gains()
    return (
        Param("k", "real", "N/m", k, minimum=0.0, doc="task-space stiffness"),
        Param(
            "A", "gain", "N m/rad", lambda n: [0.0] * (n - 1) + [g.A[-1]], doc="joint stiffness"
        ),
        Param("B", "gain", "N m s/rad", g.B[0], doc="joint damping"),
        Param("C", "gain", "1/s", g.C[0], doc="tacit learning's integration gain"),
        Param("neutral_deg", "vector", "deg", posture_deg, doc="neutral posture of A"),
    )


def _task_space_gains(k, A, B, C, neutral_deg) -> TaskSpaceGains:
    return TaskSpaceGains(neutral=tuple(math.radians(x) for x in neutral_deg), k=k, A=A, B=B, C=C)


def _pd(**gains: Any) -> FeedbackController:
    return FeedbackController(_task_space_gains(**gains))


def _tacit(**gains: Any) -> TacitLearningController:
    return TacitLearningController(_task_space_gains(**gains))


def _pd_summary(name: str):
    def summary(g: Mapping[str, Any]) -> str:
        return f"{name} (k {g['k']:g} N/m)"

    return summary


def _tacit_summary(g: Mapping[str, Any]) -> str:
    c = g["C"]
    if isinstance(c, list) and len(set(c)) == 1:
        c = c[0]  # the same gain on every joint
    shown = f"{c:g}" if isinstance(c, float) else f"{c}"
    return f"tacit (k {g['k']:g} N/m, C {shown} 1/s)"


_K = paper_gains().k
CONTROLLERS.register(
    "pd",
    _pd,
    params=_gains_params(_K),
    description="eq. 1: task-space PD",
    summary=_pd_summary("pd"),
)
CONTROLLERS.register(
    "tacit",
    _tacit,
    params=_gains_params(_K),
    description="eq. 2: PD plus tacit learning",
    summary=_tacit_summary,
)
CONTROLLERS.register(
    "high_gain_pd",
    _pd,
    params=_gains_params(controller_gains("high_gain_pd").k),
    description=f"eq. 1 with 4 k ({controller_gains('high_gain_pd').k:g} N/m)",
    summary=_pd_summary("high_gain_pd"),
)
