"""The settings of ``sequence``."""

from __future__ import annotations

import dataclasses

from pcaif.config import ConfigError

from .._common import ArmTaskConfig


@dataclasses.dataclass
class SequenceConfig(ArmTaskConfig):
    """Attributes:
    lengths, arm_init_deg: the arm.
    t1, t2, t3: target positions; start_jitter: std of a perturbation of each (plant generator).
    order: the wanted order of the targets (a permutation of 1, 2, 3), encoded in ``C`` only.
    move_target, move_step, moved_to: the target moved mid-task, when, and where to.
    touch_radius: contact distance.
    window: ``T``, continuous steps a discrete step (also the contact sensor's memory).
    rho: the discrete model's probability that a window reaches the goal.
    touch_noise: probability mass of the contact likelihood spread over all outcomes.
    step_preference, wrong_preference, stay_preference: ``C`` of the k-th wanted transition
        (``k · step_preference``), of every other pair, and of the stay intention.
    horizon, gamma: policy depth and precision of the discrete level.
    pi_visual, pi_dynamics: precision of the positions (in units of the reach) and ``Πₓ``.
    """

    lengths: list[float] = dataclasses.field(default_factory=lambda: [100.0, 140.0, 180.0, 80.0])
    arm_init_deg: list[float] = dataclasses.field(default_factory=lambda: [40.0, 30.0, 20.0, 10.0])
    t1: list[float] = dataclasses.field(default_factory=lambda: [280.0, 200.0])
    t2: list[float] = dataclasses.field(default_factory=lambda: [-220.0, 260.0])
    t3: list[float] = dataclasses.field(default_factory=lambda: [220.0, -220.0])
    start_jitter: float = 0.0
    order: list[int] = dataclasses.field(default_factory=lambda: [1, 2, 3])
    move_target: int = 3
    move_step: int = 105
    moved_to: list[float] = dataclasses.field(default_factory=lambda: [-100.0, -330.0])
    touch_radius: float = 30.0
    window: int = 10
    rho: float = 0.5
    touch_noise: float = 0.05
    step_preference: float = 6.0
    wrong_preference: float = -12.0
    stay_preference: float = -0.1
    horizon: int = 3
    gamma: float = 4.0
    pi_visual: float = 3.0
    pi_dynamics: float = 0.5

    def check(self) -> None:
        super().check()
        if len(self.arm_init_deg) != len(self.lengths):
            raise ConfigError(f"arm_init_deg needs {len(self.lengths)} entries (one per length)")
        if sorted(self.order) != [1, 2, 3]:
            raise ConfigError(f"order must be a permutation of [1, 2, 3], got {self.order}")
        if self.move_target not in (1, 2, 3):
            raise ConfigError(f"move_target must be 1, 2 or 3, got {self.move_target}")
        if not 0 < self.rho <= 1 or not 0 < self.touch_noise < 1:
            raise ConfigError(f"rho must be in (0, 1] and touch_noise in (0, 1), got {self.rho}, {self.touch_noise}")
        self.require_positive("touch_radius", "window", "horizon", "gamma", "pi_visual", "pi_dynamics")
