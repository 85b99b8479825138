"""The settings of ``depth_estimation``."""

from __future__ import annotations

import dataclasses

import torch

from pcaif.bodies.eyes import COORDINATES
from pcaif.config import ConfigError
from pcaif.hierarchy import PerspectiveProjection

from .._common import ArmTaskConfig


@dataclasses.dataclass
class DepthEstimationConfig(ArmTaskConfig):
    """Attributes:
    baseline: distance between the eyes (plant units); the eyes are at ``(∓baseline/2, 0)``.
    focal_length: ``f`` of both eyes' pinholes (image units).
    init_deg: initial gaze angles (left, right; 0 = straight ahead, positive toward ``+x``).
    limit_deg: the eyes turn within ``±limit_deg``.
    targets: ``[x, depth]`` of the target (one for every batch element, or one each); empty: drawn at
        random, one per batch element, from a generator seeded by ``seed``: depth uniform in
        ``depth_range``, direction from the head's centre uniform within ``±azimuth_deg``.
    belief_init: initial belief over the target ``[x, depth]`` (plant units).
    target_coordinates: the cause holds ``(x, depth)`` (``depth``) or ``(x, 1/depth)`` (``inverse_depth``).
    length_unit: plant units per model unit.
    pi_image: ``Π`` of the projected images (normalised image coordinates).
    pi_dynamics, fixation_gain: ``Πₓ`` and ``k`` of the fixation attractor.
    cause_rate: rate of the target belief's update.
    min_depth: the model clamps a believed point's depth in an eye's frame at this (plant units).
    noise_image: std of the image noise (image units).
    tolerance_rel: relative depth error of ``steps_to_converge``.
    """

    baseline: float = 80.0
    focal_length: float = 10.0
    init_deg: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0])
    limit_deg: float = 60.0
    targets: list[list[float]] = dataclasses.field(default_factory=list)
    depth_range: list[float] = dataclasses.field(default_factory=lambda: [50.0, 250.0])
    azimuth_deg: float = 25.0
    belief_init: list[float] = dataclasses.field(default_factory=lambda: [0.0, 150.0])
    target_coordinates: str = "inverse_depth"
    length_unit: float = 100.0
    pi_image: float = 1.0
    pi_dynamics: float = 1.0
    fixation_gain: float = 0.5
    cause_rate: float = 1.0
    min_depth: float = 5.0
    noise_image: float = 0.0
    tolerance_rel: float = 0.02

    def check(self) -> None:
        super().check()
        self.require_positive("baseline", "focal_length", "length_unit", "pi_image", "pi_dynamics", "fixation_gain")
        self.require_positive("cause_rate", "min_depth", "tolerance_rel")
        self.require_length(2, "init_deg", "belief_init", "depth_range")
        if self.target_coordinates not in COORDINATES:
            raise ConfigError(f"target_coordinates must be one of {COORDINATES}, got {self.target_coordinates!r}")
        if not 0 < self.limit_deg < 90:
            raise ConfigError(f"limit_deg must be in (0, 90), got {self.limit_deg}")
        if any(abs(a) > self.limit_deg for a in self.init_deg):
            raise ConfigError(f"init_deg: {self.init_deg} outside ±limit_deg = ±{self.limit_deg}")
        if not 0 < self.depth_range[0] <= self.depth_range[1]:
            raise ConfigError(f"depth_range must be [min, max] with 0 < min <= max, got {self.depth_range}")
        if not 0 <= self.azimuth_deg < 90:
            raise ConfigError(f"azimuth_deg must be in [0, 90), got {self.azimuth_deg}")
        if self.noise_image < 0:
            raise ConfigError(f"noise_image must be >= 0, got {self.noise_image}")
        if self.belief_init[1] <= 0:
            raise ConfigError(f"belief_init: the believed depth must be > 0 (in front of the eyes), got {self.belief_init}")
        if self.targets and len(self.targets) not in (1, self.batch_size):
            raise ConfigError(f"targets: give 1 or batch_size={self.batch_size} targets, got {len(self.targets)}")
        for i, target in enumerate(self.targets):
            self._check_target(i, target)

    def _check_target(self, i: int, target: list[float]) -> None:
        if len(target) != 2:
            raise ConfigError(f"targets[{i}]: expected [x, depth], got {target}")
        if target[1] <= 0:
            raise ConfigError(f"targets[{i}]: depth {target[1]} is not in front of the eyes (must be > 0)")
        angles = torch.deg2rad(torch.tensor(self.init_deg, dtype=torch.float64))
        eyes = PerspectiveProjection(self.eye_positions(), self.focal_length)
        if (eyes.eye_frames(angles, torch.tensor(target, dtype=torch.float64))[:, 1] <= 0).any():
            raise ConfigError(f"targets[{i}]: {target} is behind an eye at the initial gaze init_deg={self.init_deg}")

    def eye_positions(self) -> list[float]:
        """Lateral positions of the eyes on the baseline ``y = 0``."""
        return [-self.baseline / 2, self.baseline / 2]
