"""The settings of ``linear_motion`` and ``circular_motion``: the path and its geometry."""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import torch

from pcaif.config import ConfigError
from pcaif.kinematics import tree_forward_kinematics

from .._ie import IEArmConfig


@dataclasses.dataclass
class PathMotionConfig(IEArmConfig):
    """Attributes:
    path: ``line`` or ``circle``, fixed by the task (a class attribute, not a setting); direction_deg: the
    line's heading, or where the circle's centre lies
    from the start; radius: the circle's (plant units); clockwise: the circle's sense.
    path_speed: speed along the path (plant units per step); path_gain: ``k`` back onto the path.

    The hand's velocity has to pass through every level of the IE chain, and each level loses a share
    of it to the "no motion" priors of the links the path does not drive and to the elastic IE link, so
    the preset ``configs/presets/path_motion.yaml`` weakens those priors (``attractor.pi_free``,
    ``attractor.pi_orientation``) and the tasks use the stiffer IE link (preset ``stiff_ie``).
    """

    path: ClassVar[str] = "line"
    direction_deg: float = 0.0
    radius: float = 80.0
    clockwise: bool = False
    path_speed: float = 1.0
    path_gain: float = 0.5

    def check(self) -> None:
        super().check()
        self.require_positive("radius", "path_speed")
        if self.path_gain < 0:
            raise ConfigError(f"path_gain must be >= 0, got {self.path_gain}")

    def start(self) -> torch.Tensor:
        """The hand's initial position (plant units)."""
        body = self.body.spec()
        angles = torch.deg2rad(torch.tensor(body.init_deg, dtype=torch.float64))
        return tree_forward_kinematics(angles, torch.tensor(body.lengths, dtype=torch.float64), body.ancestors.double())[1][-1]

    def heading(self) -> torch.Tensor:
        a = math.radians(self.direction_deg)
        return torch.tensor([math.cos(a), math.sin(a)], dtype=torch.float64)

    def centre(self) -> torch.Tensor:
        return self.start() + self.radius * self.heading()

    def path_error(self, hand: torch.Tensor) -> torch.Tensor:
        """Distance of ``hand (…, 2)`` from the path (plant units)."""
        if self.path == "circle":
            return ((hand - self.centre().to(hand)).norm(dim=-1) - self.radius).abs()
        d = self.heading().to(hand)
        rel = hand - self.start().to(hand)
        return (rel - (rel * d).sum(-1, keepdim=True) * d).norm(dim=-1)

    def travelled(self, hand: torch.Tensor) -> torch.Tensor:
        """``(B,)`` distance covered along the path by ``hand (T, B, 2)`` (the arc length for the circle)."""
        if self.path == "circle":
            rel = hand - self.centre().to(hand)
            angle = torch.atan2(rel[..., 1], rel[..., 0])
            step = torch.atan2(torch.sin(angle.diff(dim=0)), torch.cos(angle.diff(dim=0)))
            return (step.sum(0) * (-1 if self.clockwise else 1)) * self.radius
        return ((hand[-1] - hand[0]) * self.heading().to(hand)).sum(-1)


@dataclasses.dataclass
class CircularMotionConfig(PathMotionConfig):
    path: ClassVar[str] = "circle"
