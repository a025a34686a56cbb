"""Gymnasium environments of the paper's arm (the ``gym`` extra).

Importing this package registers:

``tacitarm/LineReach-v0``
    The paper's cyclic line (its arm, start posture and 0.5 Hz line).
``tacitarm/CentreOut-v0``
    Centre-out reaching to 8 targets 10 cm from the middle of the workspace.

Both with a native vector environment for ``gymnasium.make_vec(...,
vectorization_mode="vector_entry_point")``. Options: the fields of
:class:`ReachConfig`. ``gymnasium.make("tacitarm.envs:tacitarm/LineReach-v0")``
imports this package itself.
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as exc:  # pragma: no cover - depends on the install
    raise ImportError("tacitarm.envs needs gymnasium: pip install 'tacitarm[gym]'") from exc

from tacitarm.envs.config import ACTION_MODES, CENTRE_OUT_TASK, ReachConfig, ReachCore
from tacitarm.envs.reach import ReachEnv
from tacitarm.envs.vector import ReachVectorEnv

__all__ = [
    "ACTION_MODES",
    "CENTRE_OUT_TASK",
    "ENV_IDS",
    "ReachConfig",
    "ReachCore",
    "ReachEnv",
    "ReachVectorEnv",
]

#: The registered ids and their default options.
ENV_IDS = {
    "tacitarm/LineReach-v0": {"task": "line"},
    "tacitarm/CentreOut-v0": {"task": "centre_out"},
}

for _id, _kwargs in ENV_IDS.items():
    if _id not in gymnasium.registry:
        gymnasium.register(
            id=_id,
            entry_point="tacitarm.envs.reach:ReachEnv",
            vector_entry_point="tacitarm.envs.vector:ReachVectorEnv",
            kwargs=dict(_kwargs),
        )
