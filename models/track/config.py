"""The settings of ``track``."""

from __future__ import annotations

import dataclasses

from pcaif.config import ConfigError

from .._common import ArmTaskConfig

LENGTH = 100.0


@dataclasses.dataclass
class TrackConfig(ArmTaskConfig):
    """Attributes:
    target_start_deg, target_speed_deg: the target's angle at the start and its change a step.
    belief_init_deg: initial ``μₓ`` and ``μᵥ`` (the paper starts both at 0°).
    cause_orders: 1 is the paper's static cause (``eq:v_update``, lags by ``v'/k``); 2 makes the
        cause a path ``[v, v']`` and the attractor ``k (v − x) + v'``, which removes the lag.
    pi_target, pi_target_vel: precisions of the target angle and of its velocity (embedded from
        successive samples).
    pi_dynamics, attractor_gain: ``Πₓ`` and ``k``.
    """

    target_start_deg: float = 60.0
    target_speed_deg: float = 0.8
    belief_init_deg: float = 0.0
    cause_orders: int = 2
    pi_target: float = 2.0
    pi_target_vel: float = 1.0
    pi_dynamics: float = 1.0
    attractor_gain: float = 1.0

    def check(self) -> None:
        super().check()
        if self.cause_orders not in (1, 2):
            raise ConfigError(f"cause_orders must be 1 or 2, got {self.cause_orders}")
