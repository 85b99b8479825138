"""``reacher``: the IE arm on Gymnasium's MuJoCo ``Reacher-v5`` (needs ``pcaif[gym]``). Described in ``docs/tasks.md``."""

from .config import ReacherConfig
from .task import ReacherTask

__all__ = ["ReacherConfig", "ReacherTask"]
