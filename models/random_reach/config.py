"""The settings of ``random_reach``."""

from __future__ import annotations

import dataclasses
import math

from pcaif.config import ConfigError

from .._ie import IEArmConfig

MODES = ("static", "moving", "avoid")


@dataclasses.dataclass
class RandomReachConfig(IEArmConfig):
    """Attributes:
    mode: ``static``, ``moving`` or ``avoid``.
    target_limits_deg: ``(L, 2)`` ranges of the random postures whose hand positions are the targets.
    target_speed: speed of a moving target (plant units per step); target_box: half-side of its box.
    obstacle_fraction: where the obstacle sits on the hand–target line (``avoid``); obstacle_radius: its size.
    success_tolerance: hand–target distance that counts as a success.

    ``configs/random_reach.yaml`` sets a stiffer IE link in more substeps, a stronger pull, a faster reflex
    arc and a more trusted target velocity than the other IE tasks, and enables the posture planner
    (it acts only with an obstacle: the obstacle sits in the middle of the hand's straight way, where
    attraction and repulsion alone balance or cross it).
    """

    mode: str = "static"
    target_limits_deg: list[list[float]] = dataclasses.field(
        default_factory=lambda: [[0.0, 180.0], [-10.0, 120.0], [-10.0, 120.0], [-60.0, 60.0]]
    )
    target_speed: float = 1.0
    target_box: float = 60.0
    obstacle_fraction: float = 0.5
    obstacle_radius: float = 20.0
    success_tolerance: float = 7.5

    def check(self) -> None:
        if self.mode not in MODES:
            raise ConfigError(f"mode must be one of {MODES}, got '{self.mode}'")
        self.require_length(len(self.body.spec()), "target_limits_deg")
        for j, (lo, hi) in enumerate(self.target_limits_deg):
            if not lo < hi:
                raise ConfigError(f"target_limits_deg[{j}]: need min < max, got [{lo}, {hi}]")
        self.require_positive("target_box", "success_tolerance", "obstacle_radius")
        if self.mode == "moving" and math.sqrt(2) * self.target_box >= 0.9 * sum(self.body.spec().lengths):
            raise ConfigError(f"target_box {self.target_box} is too large for this arm: its corners would be out of reach")
        if not 0.0 < self.obstacle_fraction < 1.0:
            raise ConfigError(f"obstacle_fraction must be in (0, 1), got {self.obstacle_fraction}")
        super().check()
