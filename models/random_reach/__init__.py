"""``random_reach``: a 4-DoF IE arm reaches random targets drawn inside its joint limits (DESIGN.md §5).

Described in ``docs/tasks.md``.
"""

from .config import MODES, RandomReachConfig
from .task import RandomReachTask
from .world import random_scenes

__all__ = ["MODES", "RandomReachConfig", "RandomReachTask", "random_scenes"]
