"""``sequence``: a 4-DoF arm touches three targets in the order preferred by a discrete model (``fig:interface``).

Described in ``docs/tasks.md``: the discrete level in :mod:`.model`, the plant in :mod:`.world`, the settings
in :mod:`.config`, the build and the metrics in :mod:`.task`.
"""

from .config import SequenceConfig
from .model import TARGETS, N, discrete_model, hybrid_arm, sequence_planner
from .task import SequenceTask
from .world import SequenceWorld, sequence_world

__all__ = [
    "N",
    "TARGETS",
    "SequenceConfig",
    "SequenceTask",
    "SequenceWorld",
    "discrete_model",
    "hybrid_arm",
    "sequence_planner",
    "sequence_world",
]
