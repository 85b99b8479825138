"""The settings of ``affordances``."""

from __future__ import annotations

import dataclasses

from pcaif.bodies.touch import TouchSettings
from pcaif.config import ConfigError

from .._common import ArmTaskConfig, check_workspace


@dataclasses.dataclass
class AffordancesConfig(ArmTaskConfig):
    """Attributes:
    lengths, arm_init_deg, limits_deg: the arm.
    ball_start, ball_velocity, square_start, square_velocity: straight-line motion (units a step).
    workspace: ``[xmin, ymin, xmax, ymax]`` walls around the base that the ball and the square bounce off (the
        reference's 1600 × 1000 window, the base at its centre); ``[]`` for none.
    touch_radius: contact distance of the touch sensor and of ``ball_touched_step``.
    pi_visual: precision of object and hand positions, measured in units of the arm's reach.
    pi_dynamics: ``Πₓ`` of the intention dynamics.
    touch: the tactile memory and the causes' prior it gates (:class:`~pcaif.bodies.touch.TouchSettings`).
    cause_rate: relative step size of the causes (see :class:`pcaif.Unit`).
    noise_visual: std of the position noise (units).
    """

    lengths: list[float] = dataclasses.field(default_factory=lambda: [300.0, 200.0, 100.0])
    arm_init_deg: list[float] = dataclasses.field(default_factory=lambda: [30.0, 30.0, 30.0])
    limits_deg: list[list[float]] = dataclasses.field(default_factory=lambda: [[-180.0, 180.0], [-160.0, 160.0], [-160.0, 160.0]])
    ball_start: list[float] = dataclasses.field(default_factory=lambda: [450.0, 0.0])
    ball_velocity: list[float] = dataclasses.field(default_factory=lambda: [-0.6, 1.6])
    square_start: list[float] = dataclasses.field(default_factory=lambda: [-250.0, 300.0])
    square_velocity: list[float] = dataclasses.field(default_factory=lambda: [1.7, 0.0])
    workspace: list[float] = dataclasses.field(default_factory=lambda: [-800.0, -500.0, 800.0, 500.0])
    start_jitter: float = 0.0
    touch_radius: float = 40.0
    pi_visual: float = 4.0
    pi_dynamics: float = 0.5
    touch: TouchSettings = dataclasses.field(default_factory=TouchSettings)
    cause_rate: float = 0.3
    noise_visual: float = 0.0

    def check(self) -> None:
        super().check()
        self.require_length(2, "ball_start", "ball_velocity", "square_start", "square_velocity")
        joints = len(self.lengths)
        if len(self.arm_init_deg) != joints or len(self.limits_deg) != joints:
            raise ConfigError(f"arm_init_deg and limits_deg need {joints} entries (one per length)")
        self.require_positive("pi_visual", "pi_dynamics", "touch_radius", "cause_rate")
        check_workspace(self.workspace, self.touch_radius / 2)
