"""Physics engines behind one interface, chosen by name from :data:`ENGINES`.

``"native"`` is tacitarm's own compiled engine; ``"mujoco"`` plugs in behind
the same :class:`Engine` interface (the ``mujoco`` package is imported only
when a MuJoCo engine is built). A new engine registers itself in its own file
(:meth:`tacitarm._registry.Registry.register`), with the schema of its options
(``params``): ``"ode"``'s stepper, ERP, CFM and inertia
(:data:`tacitarm.engines.ode.engine.OPTIONS`). A run's options are its own
field, :attr:`tacitarm.Run.engine_options`, checked by that schema
(:func:`engine_options`) where the run is prepared and passed to the engine's
constructor as keyword arguments.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from tacitarm import _validation as v
from tacitarm.engines.base import ENGINES, Engine
from tacitarm.engines.mujoco import MujocoEngine
from tacitarm.engines.native import NativeEngine
from tacitarm.engines.ode import OdeEngine  # noqa: F401  (registers "ode"; loads ODE lazily)

__all__ = [
    "ENGINES",
    "Engine",
    "MujocoEngine",
    "NativeEngine",
    "engine_class",
    "engine_names",
    "engine_options",
]


def engine_names() -> tuple[str, ...]:
    """The registered engines' names."""
    return ENGINES.names()


def engine_options(
    name: str, options: Mapping[str, Any] | None = None, where: str = "engine_options"
) -> dict[str, Any]:
    """``options`` of engine ``name`` checked by its schema, every default filled in.

    Raises
    ------
    ParameterError
        For an unknown engine, an unknown key (naming the key, the value and the
        engine's keys) or a value out of its bounds (naming ``where.key``).
    """
    part = ENGINES.get(name, "engine")
    if not isinstance(options, Mapping | None):
        raise v.ParameterError(
            f"{where}: must be a table of the options of engine {part.name!r}, "
            f"got {v._fmt(options)}"
        )
    given = dict(options or {})
    for key, value in given.items():
        if key not in part.keys:
            allowed = (
                f"its options are {sorted(part.keys)}"
                if part.keys
                else "it takes no options (leave engine_options out)"
            )
            raise v.ParameterError(
                f"{where}.{v.quote_key(str(key))}: engine {part.name!r} has no option "
                f"{key!r} (given {v._fmt(value)}); {allowed}{v.did_you_mean(str(key), part.keys)}"
            )
    return part.resolve(where, given)


def engine_class(name: str, where: str = "engine") -> Callable[..., Engine]:
    """What builds engine ``name``: its registered class (an error names ``where``).

    It is called ``(arm, dt, integrator, **options)``, the options checked by
    :func:`engine_options` (as :func:`tacitarm.simulation.run.prepare` does).
    """
    return ENGINES.get(name, where).factory
