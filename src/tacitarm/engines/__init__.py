"""Physics engines behind one interface, chosen by name.

``"native"`` is tacitarm's own compiled engine. ``"mujoco"`` plugs in behind
the same :class:`Engine` interface.
"""

from __future__ import annotations

from tacitarm import _validation as v
from tacitarm.engines.base import Engine
from tacitarm.engines.native import NativeEngine

__all__ = ["ENGINE_NAMES", "Engine", "NativeEngine", "engine_class"]

ENGINE_NAMES = ("native", "mujoco")


def engine_class(name: str) -> type[Engine]:
    """Return the engine class registered under ``name``.

    ``"mujoco"`` is imported on demand, so that tacitarm runs without it.
    """
    v.choice("engine", name, ENGINE_NAMES)
    if name == "mujoco":
        from tacitarm.engines.mujoco import MujocoEngine

        return MujocoEngine
    return NativeEngine
