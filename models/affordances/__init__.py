"""``affordances``: touch a moving ball, then track a moving square (``fig:example_modulation``).

Described in ``docs/tasks.md``: the arm unit in :mod:`.model`, the plant in :mod:`.world`, the settings in
:mod:`.config`, the build and the metrics in :mod:`.task`.
"""

from .config import AffordancesConfig
from .model import OBJECTS, arm_unit
from .task import AffordancesTask
from .world import scene_plant

__all__ = ["OBJECTS", "AffordancesConfig", "AffordancesTask", "arm_unit", "scene_plant"]
