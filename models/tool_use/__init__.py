"""``tool_use``: a 4-DoF arm grasps a drifting stick by its near end and keeps its far end on a moving ball
(``fig:hhm``, ``fig:example_tool_use``).

Described in ``docs/tasks.md``: the discrete model in :mod:`.discrete`, the continuous agent, its three pathways, the
stick's virtual level and the hybrid level in :mod:`.model`, the plant in :mod:`.world`, the settings in
:mod:`.config`, the build and the metrics in :mod:`.task`.
"""

from .config import ARM, PlanSettings, SceneSettings, ToolSettings, ToolUseConfig
from .discrete import discrete_agent
from .model import hybrid_levels, reach_intentions, tool_use_agent
from .task import ToolUseTask
from .world import ToolUseWorld, directions, tool_use_world

__all__ = [
    "ARM",
    "PlanSettings",
    "SceneSettings",
    "ToolSettings",
    "ToolUseConfig",
    "ToolUseTask",
    "ToolUseWorld",
    "directions",
    "discrete_agent",
    "hybrid_levels",
    "reach_intentions",
    "tool_use_agent",
    "tool_use_world",
]
