"""Physics engines behind one interface, chosen by name from :data:`ENGINES`.

``"native"`` is tacitarm's own compiled engine; ``"mujoco"`` plugs in behind
the same :class:`Engine` interface (the ``mujoco`` package is imported only
when a MuJoCo engine is built). A new engine registers itself in its own file
(:meth:`tacitarm._registry.Registry.register`).
"""

from __future__ import annotations

from tacitarm.engines.base import ENGINES, Engine
from tacitarm.engines.mujoco import MujocoEngine
from tacitarm.engines.native import NativeEngine
from tacitarm.engines.ode import OdeEngine  # noqa: F401  (registers "ode"; loads ODE lazily)

__all__ = ["ENGINES", "Engine", "MujocoEngine", "NativeEngine", "engine_class", "engine_names"]


def engine_names() -> tuple[str, ...]:
    """The registered engines' names."""
    return ENGINES.names()


def engine_class(name: str, where: str = "engine") -> type[Engine]:
    """The engine class registered under ``name`` (an error names ``where`` and the choices)."""
    return ENGINES.get(name, where).factory
