"""The paper's setup, in one place: Hayashibe & Shimoda (2014).

:mod:`tacitarm.paper.setup` holds what the paper specifies (section 2.4: the
arm, the gains of eq. 4, the line of eq. 3, the start posture, the 70 s runs)
and the named scenarios built from it; :mod:`tacitarm.paper.published` holds
the numbers the paper prints (Tables 1 and 2, the FF/FB shares of its
discussion), used only to print beside ours and to set test bands.
Everything else in tacitarm imports these; nothing copies them.
"""

from tacitarm.paper import published
from tacitarm.paper.setup import (
    COM_CHOICES,
    CONTROLLER_NAMES,
    PAPER_DURATION,
    PAPER_INERTIAS,
    PAPER_LENGTHS,
    PAPER_LOADS,
    PAPER_MASS_SCALE,
    PAPER_MASSES,
    START_POSTURE,
    Scenario,
    controller_gains,
    make_controller,
    paper_arm,
    paper_gains,
    paper_task,
    scenario,
    scenario_names,
)

__all__ = [
    "COM_CHOICES",
    "CONTROLLER_NAMES",
    "PAPER_DURATION",
    "PAPER_INERTIAS",
    "PAPER_LENGTHS",
    "PAPER_LOADS",
    "PAPER_MASSES",
    "PAPER_MASS_SCALE",
    "START_POSTURE",
    "Scenario",
    "controller_gains",
    "make_controller",
    "paper_arm",
    "paper_gains",
    "paper_task",
    "published",
    "scenario",
    "scenario_names",
]
