"""Config shared by the arm tasks: the run settings and the proprioceptive pathway."""

from __future__ import annotations

import dataclasses

from pcaif import Task
from pcaif.bodies import ProprioSettings
from pcaif.config import TaskConfig


@dataclasses.dataclass
class ArmTaskConfig(TaskConfig):
    """Settings of every arm task: the run's and the proprioceptive pathway's (``proprio``)."""

    proprio: ProprioSettings = dataclasses.field(default_factory=ProprioSettings)


class ArmTask(Task):
    """A task whose config has the arm's ``lengths``: the drawing area covers the arm's reach."""

    @property
    def extent(self) -> float:
        return 1.05 * sum(self.cfg.lengths)
