"""tacitarm's own compiled physics engine."""

from tacitarm.engines.native.engine import NativeEngine

__all__ = ["NativeEngine"]
