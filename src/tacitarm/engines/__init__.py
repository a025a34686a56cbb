"""Physics engines behind one interface, chosen by name from :data:`ENGINES`.

``"native"`` is tacitarm's own compiled engine; ``"mujoco"`` plugs in behind
the same :class:`Engine` interface (the ``mujoco`` package is imported only
when a MuJoCo engine is built). A new engine registers itself in its own file
(:meth:`tacitarm._registry.Registry.register`), with the schema of its options
(``params``): ``"ode"``'s stepper, ERP, CFM and inertia
(:data:`tacitarm.engines.ode.engine.OPTIONS`). A run's options travel with its
engine's name (:func:`configured`, :class:`EngineChoice`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from typing import Any

from tacitarm import _validation as v
from tacitarm.engines.base import ENGINES, Engine, EngineChoice
from tacitarm.engines.mujoco import MujocoEngine
from tacitarm.engines.native import NativeEngine
from tacitarm.engines.ode import OdeEngine  # noqa: F401  (registers "ode"; loads ODE lazily)

__all__ = [
    "ENGINES",
    "Engine",
    "EngineChoice",
    "MujocoEngine",
    "NativeEngine",
    "configured",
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


def configured(name: str, options: Mapping[str, Any] | None = None, **more: Any) -> str:
    """Engine ``name`` with ``options``, as a :class:`tacitarm.Run`'s ``engine`` takes it.

    ``configured("ode", stepper="quick", erp=0.5)`` is an :class:`EngineChoice`:
    the name ``"ode"`` carrying the checked options, every default filled in
    (:func:`engine_options`). Without options it is the plain name.
    """
    if not isinstance(options, Mapping | None):
        return engine_options(name, options)  # raises, naming what was given
    given = {**dict(options or {}), **more}
    if not given:
        ENGINES.get(name, "engine")
        return str(name)
    return EngineChoice(str(name), engine_options(name, given))


def engine_class(name: str, where: str = "engine") -> Callable[..., Engine]:
    """What builds engine ``name``: its registered class (an error names ``where``).

    For an :class:`EngineChoice` with options, the class with those options
    bound (``functools.partial``), called like the class.
    """
    factory = ENGINES.get(str.__str__(name), where).factory
    options = name.options if isinstance(name, EngineChoice) else {}
    return functools.partial(factory, **options) if options else factory
