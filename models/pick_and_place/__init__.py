"""``pick_and_place``: a 4-DoF arm with a two-finger hand picks a ball bouncing in a box and places it at a goal
(``fig:example_grasping``, ``fig:interface``).

Described in ``docs/tasks.md``: the discrete model in :mod:`.discrete`, the continuous agent and its hybrid levels
in :mod:`.model`, the plant in :mod:`.world`, the settings in :mod:`.config`, the build and the metrics in
:mod:`.task`.
"""

from .config import ARM, FINGERS, GraspSettings, PickAndPlaceConfig, PlanSettings, SceneSettings
from .discrete import discrete_agent
from .model import hybrid_levels, pick_and_place_agent, reach_intentions
from .task import PickAndPlaceTask
from .world import PickAndPlaceWorld, ball_starts, pick_and_place_world

__all__ = [
    "ARM",
    "FINGERS",
    "GraspSettings",
    "PickAndPlaceConfig",
    "PickAndPlaceTask",
    "PickAndPlaceWorld",
    "PlanSettings",
    "SceneSettings",
    "ball_starts",
    "discrete_agent",
    "hybrid_levels",
    "pick_and_place_agent",
    "pick_and_place_world",
    "reach_intentions",
]
