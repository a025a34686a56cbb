"""The Open Dynamics Engine behind tacitarm's engine interface (needs the ODE library).

Importing this package never loads ODE: the shared library is opened when
the first :class:`OdeEngine` is built (see :mod:`tacitarm.engines.ode._lib`).
"""

from tacitarm.engines.ode.engine import STEPPERS, OdeEngine, ode_bodies

__all__ = ["STEPPERS", "OdeEngine", "ode_bodies"]
