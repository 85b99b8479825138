"""The defaults of a discrete plan over hybrid levels (``HybridInterface``): one place for what every task shares."""

from __future__ import annotations

import dataclasses

from ..core.settings import Settings

__all__ = ["PlanSettings"]


@dataclasses.dataclass
class PlanSettings(Settings):
    """A discrete model linked to hybrid levels, and the reach level's intentions; a task subclasses it with its own.

    Attributes:
        reach_gain: ``λ_ext``, the gain of a hand's intentions toward a target (the reference code's 0.6 in its
            normalised units; 1.5 in arm lengths, where the hand reaches a static target in about 50 steps at dt 0.3).
        period: continuous steps a discrete step (the reference code's ``n_tau``); window: of the levels' comparison.
        horizon, gamma: the policies' depth and precision.
        arrive: the discrete model's probability that a period of moving toward a target gets there.
        held_preference: ``C`` of the object held.
    """

    reach_gain: float = 1.5
    period: int = 10
    window: int = 10
    horizon: int = 3
    gamma: float = 8.0
    arrive: float = 0.5
    held_preference: float = 2.0

    def check(self) -> None:
        self.require_positive("reach_gain", "gamma")
        self.require_at_least(1, "period", "window", "horizon")
        self.require_probability("arrive")
