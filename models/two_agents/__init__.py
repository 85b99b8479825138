"""``two_agents``: two arms with conflicting goals, each modelling the other in its own frame (``fig:frames_objects``).

Described in ``docs/tasks.md``: the bodies in :mod:`.world`, each agent's model and the group in :mod:`.model`,
the settings in :mod:`.config`, the build and the metrics in :mod:`.task`.
"""

from pcaif import AgentGroup

from .config import TwoAgentsConfig
from .model import agent_group, build_member
from .task import TwoAgentsTask
from .world import forest

__all__ = ["AgentGroup", "TwoAgentsConfig", "TwoAgentsTask", "agent_group", "build_member", "forest"]
