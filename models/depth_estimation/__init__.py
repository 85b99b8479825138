"""``depth_estimation``: two eyes verge on a target and infer its depth (``fig:example_camera``, Priorelli 2023c).

Described in ``docs/tasks.md``: the eyes' model in :mod:`.model`, the plant, the errors against it and its top view
in :mod:`.world`, the settings in :mod:`.config`, the build and the metrics in :mod:`.task`.
"""

from .config import DepthEstimationConfig
from .model import believed_target, build_agent
from .task import DepthEstimationTask
from .world import draw_targets, draw_top_view, estimation_errors, eyes_world

__all__ = [
    "DepthEstimationConfig",
    "DepthEstimationTask",
    "believed_target",
    "build_agent",
    "draw_targets",
    "draw_top_view",
    "estimation_errors",
    "eyes_world",
]
