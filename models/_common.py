"""Config shared by the arm tasks: the run settings, the proprioceptive pathway, and the walls objects bounce off."""

from __future__ import annotations

import dataclasses

from pcaif import Task
from pcaif.bodies import ProprioSettings
from pcaif.config import ConfigError, TaskConfig


@dataclasses.dataclass
class ArmTaskConfig(TaskConfig):
    """Settings of every arm task: the run's and the proprioceptive pathway's (``proprio``)."""

    proprio: ProprioSettings = dataclasses.field(default_factory=ProprioSettings)


class ArmTask(Task):
    """A task whose config has the arm's ``lengths``: the drawing area covers the arm's reach."""

    @property
    def extent(self) -> float:
        return 1.05 * sum(self.cfg.lengths)


def check_workspace(workspace: list[float], size: float) -> None:
    """Refuse a ``workspace`` that is not ``[]`` or ``[xmin, ymin, xmax, ymax]`` with room for an object of radius ``size``."""
    if workspace and (
        len(workspace) != 4 or not (workspace[0] + size < workspace[2] - size and workspace[1] + size < workspace[3] - size)
    ):
        raise ConfigError(
            f"workspace must be [] or [xmin, ymin, xmax, ymax] with room for objects of radius {size} "
            f"(xmin + {size} < xmax - {size}, and so for y), got {workspace}"
        )


def walls(workspace: list[float], size: float) -> list[float] | None:
    """The box that the centre of an object of radius ``size`` bounces in: the ``workspace``
    ``[xmin, ymin, xmax, ymax]`` less ``size`` (its edge meets the wall), or ``None`` for an empty workspace."""
    if not workspace:
        return None
    xmin, ymin, xmax, ymax = workspace
    return [xmin + size, ymin + size, xmax - size, ymax - size]
