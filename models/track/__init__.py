"""``track``: a 1-DoF agent follows a rotating target encoded as a hidden cause (``fig:example_tracking``).

Described in ``docs/tasks.md``.
"""

from .config import LENGTH, TrackConfig
from .model import cause_angle
from .task import TrackTask
from .world import track_world

__all__ = ["LENGTH", "TrackConfig", "TrackTask", "cause_angle", "track_world"]
