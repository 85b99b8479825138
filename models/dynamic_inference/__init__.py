"""``dynamic_inference``: which object is the arm following? Inferred from its own trajectory (``fig:example_inference``).

Described in ``docs/tasks.md``: the arm unit and its hybrid unit in :mod:`.model`, the plant in :mod:`.world`,
the settings in :mod:`.config`, the build and the metrics in :mod:`.task`.
"""

from .config import OBJECTS, DynamicInferenceConfig
from .model import hybrid_arm
from .task import DynamicInferenceTask
from .world import DrivenArm, driven_arm

__all__ = [
    "OBJECTS",
    "DrivenArm",
    "DynamicInferenceConfig",
    "DynamicInferenceTask",
    "driven_arm",
    "hybrid_arm",
]
