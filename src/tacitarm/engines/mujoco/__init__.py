"""MuJoCo behind tacitarm's engine interface (needs the ``mujoco`` package)."""

from tacitarm.engines.mujoco.engine import MujocoEngine
from tacitarm.engines.mujoco.model import mujoco_xml

__all__ = ["MujocoEngine", "mujoco_xml"]
