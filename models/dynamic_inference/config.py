"""The settings of ``dynamic_inference``, and the two objects it tells apart."""

from __future__ import annotations

import dataclasses

from pcaif.config import ConfigError

from .._common import ArmTaskConfig, check_workspace

OBJECTS = ("ball", "square")  #: entity 1 and 2 of the factorised hidden states; cause 0 and 1
OBJECT_SIZE = 10.0  #: radius (ball) and half side (square) of both objects


@dataclasses.dataclass
class DynamicInferenceConfig(ArmTaskConfig):
    """Attributes:
    length: the arm's one link; arm_init_deg: its initial angle (the agent's belief starts there too).
    ball_start, ball_velocity, square_start, square_velocity: straight-line motion (units a step).
    workspace: ``[xmin, ymin, xmax, ymax]`` walls around the base that both objects bounce off (default ±400, twice
        the default length on each side, the drawn scene; ``[]`` for none). Without walls the objects leave for good;
        the vision sees them at the edge of the reach (``ReachSensor``), so their angle beliefs stay on their
        directions (seen where they are, an object at distance ``r`` would stiffen its angle's update by
        ``r / length``, past the explicit step's bound beyond ``r ≈ 2 length / (dt Π_visual)``, about 660).
    start_jitter: std of a Gaussian perturbation of both objects' starts (drawn from the plant's generator).
    switch_steps: plant steps at which the followed object changes (ball first).
    drive_gain: ``k_drive`` of the plant's steering (per time unit).
    intention_gain: ``k`` of the agent's reduced priors ``fₘ = k (x_m − x_self)``.
    window: ``T``, steps of evidence accumulation (the paper uses 30).
    prior: ``H_v`` over (ball, square).
    pi_visual: precision of hand and object positions, in units of the arm's length.
    pi_dynamics: ``Πₓ`` of the intention dynamics (``eq:precisions``, also ``Π_{x,m}``).
    noise_visual: std of the position noise (units).
    """

    length: float = 200.0
    arm_init_deg: float = 90.0
    ball_start: list[float] = dataclasses.field(default_factory=lambda: [-30.0, 150.0])
    ball_velocity: list[float] = dataclasses.field(default_factory=lambda: [-0.5, 0.0])
    square_start: list[float] = dataclasses.field(default_factory=lambda: [30.0, 100.0])
    square_velocity: list[float] = dataclasses.field(default_factory=lambda: [0.5, 0.0])
    workspace: list[float] = dataclasses.field(default_factory=lambda: [-400.0, -400.0, 400.0, 400.0])
    start_jitter: float = 0.0
    switch_steps: list[int] = dataclasses.field(default_factory=lambda: [200, 400])
    drive_gain: float = 0.5
    intention_gain: float = 0.5
    window: int = 30
    prior: list[float] = dataclasses.field(default_factory=lambda: [0.5, 0.5])
    pi_visual: float = 2.0
    pi_dynamics: float = 2.0
    noise_visual: float = 0.0

    def check(self) -> None:
        super().check()
        self.require_positive("length", "drive_gain", "intention_gain", "window", "pi_visual", "pi_dynamics")
        if len(self.prior) != len(OBJECTS):
            raise ConfigError(f"prior needs {len(OBJECTS)} entries (ball, square), got {self.prior}")
        check_workspace(self.workspace, OBJECT_SIZE)
        if any(s < 0 for s in self.switch_steps):
            raise ConfigError(f"switch_steps must be >= 0, got {self.switch_steps}")
