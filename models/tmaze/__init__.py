"""``tmaze``: the discrete T-maze (``sec:dyn_plan``): visit the cue, then the arm it points to.

Described in ``docs/tasks.md``.
"""

from .config import CUE, REWARD, TRIAL_LENGTH, TMazeConfig
from .task import TMazeTask

__all__ = ["CUE", "REWARD", "TMazeConfig", "TMazeTask", "TRIAL_LENGTH"]
