"""Model-based tools: minimum-energy optimal control and model-based baselines.

They know the plant (a :class:`PlantModel` or the arm itself); the model-free
controllers of :mod:`tacitarm.controllers` never import from here.
"""

from tacitarm.optimal.model import PlantModel

__all__ = ["PlantModel"]
