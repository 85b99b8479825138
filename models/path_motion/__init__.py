"""``linear_motion`` and ``circular_motion``: the hand of a 4-DoF IE arm follows a straight line or a circle

Described in ``docs/tasks.md``.
"""

from .config import CircularMotionConfig, PathMotionConfig
from .task import CircularMotionTask, LinearMotionTask, PathMotionTask

__all__ = ["CircularMotionConfig", "CircularMotionTask", "LinearMotionTask", "PathMotionConfig", "PathMotionTask"]
