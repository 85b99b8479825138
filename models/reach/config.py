"""The settings of ``reach``."""

from __future__ import annotations

import dataclasses

from .._common import ArmTaskConfig

LENGTH = 100.0  #: drawing only: the task is about the angle


@dataclasses.dataclass
class ReachConfig(ArmTaskConfig):
    """Attributes:
    rho_deg: target angle ``ρ``.
    belief_init_deg: initial belief ``μₓ``; arm_init_deg: initial real angle.
    pi_dynamics: ``Πₓ`` of the attractor. The prior ``Π_η,x`` is 0 in the paper: no prior term.
    tolerance_deg: threshold of ``steps_to_1deg``.
    """

    rho_deg: float = 120.0
    belief_init_deg: float = -40.0
    arm_init_deg: float = 0.0
    pi_dynamics: float = 2.0
    tolerance_deg: float = 1.0
