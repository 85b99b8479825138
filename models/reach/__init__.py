"""``reach``: a 1-DoF agent reaches a target angle with the attractor ``f = ρ − x`` (``fig:example_reaching``).

Described in ``docs/tasks.md``.
"""

from .config import LENGTH, ReachConfig
from .task import ReachTask

__all__ = ["LENGTH", "ReachConfig", "ReachTask"]
