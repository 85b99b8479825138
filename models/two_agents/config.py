"""The settings of ``two_agents``."""

from __future__ import annotations

import dataclasses
import math

from pcaif.bodies import AttractorSettings, IELinkSettings, ProprioSettings, ie_proprio
from pcaif.config import ConfigError
from pcaif.kinematics import BodySpec

from .._common import ArmTaskConfig
from .world import forest


@dataclasses.dataclass
class TwoAgentsConfig(ArmTaskConfig):
    """Attributes:
    lengths_a, init_a_deg, lengths_b, init_b_deg: the two chains (b's angles in the world frame).
    base_b: where ``b``'s base is (``a``'s is the origin).
    goal_link_b: the link of ``b`` whose end ``a`` reaches (0: ``b``'s elbow); ``b`` reaches ``a``'s hand.
    proprio, ie, attractor, pi_vision, length_unit: as in the IE arms (:class:`pcaif.bodies.IEArmSettings`);
    ``pi_vision_other`` weighs the observed positions of the other agent's links (and of its base).
    """

    lengths_a: list[float] = dataclasses.field(default_factory=lambda: [50.0, 50.0, 50.0, 40.0, 30.0])
    init_a_deg: list[float] = dataclasses.field(default_factory=lambda: [60.0, 20.0, 20.0, 10.0, 10.0])
    lengths_b: list[float] = dataclasses.field(default_factory=lambda: [100.0, 80.0, 60.0])
    init_b_deg: list[float] = dataclasses.field(default_factory=lambda: [120.0, 20.0, 20.0])
    base_b: list[float] = dataclasses.field(default_factory=lambda: [280.0, 0.0])
    goal_link_b: int = 0
    proprio: ProprioSettings = dataclasses.field(default_factory=ie_proprio)
    ie: IELinkSettings = dataclasses.field(default_factory=IELinkSettings)
    attractor: AttractorSettings = dataclasses.field(default_factory=AttractorSettings)
    pi_vision: float = 0.4
    pi_vision_other: float = 1.0
    length_unit: float = 60.0

    def check(self) -> None:
        super().check()
        self.require_length(len(self.lengths_a), "init_a_deg")
        self.require_length(len(self.lengths_b), "init_b_deg")
        self.require_length(2, "base_b")
        self.require_positive("pi_vision", "pi_vision_other", "length_unit")
        if not 0 <= self.goal_link_b < len(self.lengths_b):
            raise ConfigError(f"goal_link_b: {self.goal_link_b} is not a link of b's {len(self.lengths_b)}-link chain")
        if math.hypot(*self.base_b) == 0:
            raise ConfigError("base_b: the two bases must differ")

    def world(self) -> BodySpec:
        """Both arms in one tree (world frame): a's links, the mount (origin → b's base), b's links."""
        mount = math.degrees(math.atan2(self.base_b[1], self.base_b[0]))
        return BodySpec(
            forest(
                self.lengths_a,
                self.init_a_deg,
                math.hypot(*self.base_b),
                mount,
                self.lengths_b,
                [a - mount for a in self.init_b_deg],
            )
        )
