"""The settings of ``tmaze`` and the T-maze's outcome indices."""

from __future__ import annotations

import dataclasses

from pcaif.config import ConfigError, TaskConfig
from pcaif.discrete.worlds import TMAZE_LOCATIONS

CUE = TMAZE_LOCATIONS.index("cue")

REWARD = 1  #: index of the "reward" outcome of the reward modality

TRIAL_LENGTH = 3  #: observations per trial: the start and the outcome of each of the two moves


@dataclasses.dataclass
class TMazeConfig(TaskConfig):
    """Attributes:
    steps: rollout steps (three a trial).
    horizon: policy length ``T`` (all ``4^T`` move sequences).
    reward_probability: chance that the rewarded arm pays (the other arm punishes with it).
    cue_validity: chance that the cue shows the true context.
    reward_preference: ``C`` of reward (+) and loss (−), in nats.
    context_left_probability: how often the process puts the reward on the left (the agent's ``D`` is flat).
    gamma: policy precision. action_selection: ``deterministic`` or ``stochastic``; action_precision: its ``α``.
    learn_D: learn the context prior from the trials (Dirichlet counts ``pD``, starting at ``d0``).
    d0: initial Dirichlet count of every state in ``pD``.
    """

    horizon: int = 2
    reward_probability: float = 0.98
    cue_validity: float = 1.0
    reward_preference: float = 3.0
    context_left_probability: float = 0.5
    gamma: float = 1.0
    action_selection: str = "deterministic"
    action_precision: float = 16.0
    learn_D: bool = False
    d0: float = 1.0

    def check(self) -> None:
        super().check()
        self.require_positive("horizon", "gamma", "action_precision", "d0")
        for name in ("reward_probability", "cue_validity", "context_left_probability"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ConfigError(f"{name} must lie in [0, 1], got {getattr(self, name)}")
