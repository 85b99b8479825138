"""The settings of ``pick_and_place``: the arm and its hand, the scene, the grasp rule and the plan."""

from __future__ import annotations

import dataclasses

from pcaif.bodies import BodySettings, ProprioSettings
from pcaif.bodies.ie_arm import IELinkSettings, JointLimitSettings
from pcaif.config import ConfigError, TaskConfig
from pcaif.core.settings import Settings

ARM = ("trunk", "shoulder", "elbow", "wrist")  #: the arm's links; the hand is the wrist's end
FINGERS = ("thumb1", "index1", "thumb2", "index2")  #: the grip joints, in the order of the open and closed angles
ARM_LENGTH = 460.0  #: the arm's length to the wrist's end: the model's unit of length (``body.length_unit``)


def hand_links() -> list[dict]:
    """The 4-DoF arm (100/140/180/40) and its two fingers (thumb and index, 70 + 60 each), open at ±50°; the shoulder
    and the elbow turn within ±150°, the wrist within ±90°."""
    lengths, init = [100.0, 140.0, 180.0, 40.0], [30.0, 30.0, 30.0, 30.0]
    limits = [[-540.0, 540.0], [-150.0, 150.0], [-150.0, 150.0], [-90.0, 90.0]]  # the base turns on and on
    arm = [
        {"name": name, "parent": k - 1, "length": length, "init_deg": angle, "limits_deg": limit}
        for k, (name, length, angle, limit) in enumerate(zip(ARM, lengths, init, limits, strict=True))
    ]
    fingers = [
        {"name": "thumb1", "parent": "wrist", "length": 70.0, "init_deg": 50.0},
        {"name": "index1", "parent": "wrist", "length": 70.0, "init_deg": -50.0},
        {"name": "thumb2", "parent": "thumb1", "length": 60.0, "init_deg": 0.0},
        {"name": "index2", "parent": "index1", "length": 60.0, "init_deg": 0.0},
    ]
    return arm + fingers


@dataclasses.dataclass
class GraspSettings(Settings):
    """The hand and the plant's grasp rule (:class:`~pcaif.plants.GraspWorld`).

    Attributes:
        open_deg, closed_deg: the fingers' angles (``FINGERS`` order) of the open and the closed hand; closed,
            the two fingertips meet 125 in front of the wrist.
        radius: the ball is picked when the grip closes with it within ``radius`` of the hand (the wrist's end).
        closed_at: the closure (0 open, 1 closed) at which the grip counts as closed.
    """

    open_deg: list[float] = dataclasses.field(default_factory=lambda: [50.0, -50.0, 0.0, 0.0])
    closed_deg: list[float] = dataclasses.field(default_factory=lambda: [15.0, -15.0, -33.0, 33.0])
    radius: float = 50.0
    closed_at: float = 0.8

    def check(self) -> None:
        self.require_length(len(FINGERS), "open_deg", "closed_deg")
        self.require_positive("radius", "closed_at")


@dataclasses.dataclass
class SceneSettings(Settings):
    """The ball and the goal.

    Attributes:
        box: ``[xmin, ymin, xmax, ymax]`` of the walls the ball bounces off (the arm's base at the origin).
        ball_radius: the ball's size (its centre bounces in the box less it).
        ball_speed: units a step (the reference's 40 units a second at 10/60 s a cycle); each scene draws the
            ball's start uniformly in the box and its direction uniformly.
        goal: where to place the ball; place_radius: released within this of the goal counts as placed.
    """

    box: list[float] = dataclasses.field(default_factory=lambda: [-1300.0, -800.0, 1300.0, 800.0])
    ball_radius: float = 24.0
    ball_speed: float = 40.0 / 6.0
    goal: list[float] = dataclasses.field(default_factory=lambda: [-250.0, 250.0])
    place_radius: float = 20.0

    def check(self) -> None:
        self.require_length(4, "box")
        self.require_length(2, "goal")
        self.require_positive("ball_radius", "place_radius")
        self.require_nonnegative("ball_speed")
        xmin, ymin, xmax, ymax = self.box
        if not (xmax - xmin > 2 * self.ball_radius and ymax - ymin > 2 * self.ball_radius):
            raise ConfigError(f"box {self.box} is too small for a ball of radius {self.ball_radius}")


@dataclasses.dataclass
class SightSettings(Settings):
    """What the extrinsic unit sees (in arm lengths): the self's hand and the ball, at the IE arm's precisions
    (:class:`~pcaif.bodies.ie_arm.VisionSettings`' ``pi_links`` and ``pi_objects``).

    Attributes:
        pi_hand: precision of the seen hand (the wrist's end).
        pi_ball: precision of the seen ball (seen at the edge of the reach when it is out of reach).
    """

    pi_hand: float = 0.4
    pi_ball: float = 4.0

    def check(self) -> None:
        self.require_positive("pi_hand", "pi_ball")


@dataclasses.dataclass
class PlanSettings(Settings):
    """The hybrid levels and the discrete model above them (:mod:`.discrete`).

    Attributes:
        reach_gain: ``λ_ext`` of the hand's intentions (toward the ball, toward the goal).
        reach_speed: their cap (arm lengths per unit time, :class:`~pcaif.hybrid.HybridLevel`'s ``max_speed``).
        grip_gain: ``λ_int`` of the fingers' intentions (open, closed).
        pi_hand: ``Πₓ`` of the self's hand (the reach intentions; the IE arm's ``attractor.pi``).
        pi_fingers: ``Πₓ`` of the self's fingers (the grip intentions; the IE arm's ``posture.pi_dynamics``).
        pi_free: ``Πₓ`` of every other entry ("no motion": the arm's angles, the ball's posture and hand; the IE
            arm's ``attractor.pi_free``).
        period: continuous steps a discrete step; window: of the levels' model comparison.
        horizon, gamma: the policies' depth and precision.
        arrive: the discrete model's probability that a period of moving the hand toward the ball or the goal
            brings it there.
        grasp_success: its probability that closing the open hand at the ball picks it.
        cause_noise: probability mass of each hybrid cause's ``A⁽ⁱ⁾`` spread over the other intentions.
        held_preference, placed_preference: ``C`` of the ball held and placed (free: 0).
    """

    reach_gain: float = 1.5
    reach_speed: float = 0.2
    grip_gain: float = 2.0
    pi_hand: float = 1.6
    pi_fingers: float = 1.0
    pi_free: float = 0.1
    period: int = 10
    window: int = 10
    horizon: int = 3
    gamma: float = 8.0
    arrive: float = 0.5
    grasp_success: float = 0.9
    cause_noise: float = 0.02
    held_preference: float = 2.0
    placed_preference: float = 4.0

    def check(self) -> None:
        self.require_positive("reach_gain", "reach_speed", "grip_gain", "pi_hand", "pi_fingers", "pi_free", "gamma")
        self.require_at_least(1, "period", "window", "horizon")
        for name in ("arrive", "grasp_success"):
            if not 0 < getattr(self, name) <= 1:
                raise ConfigError(f"{name} must be in (0, 1], got {getattr(self, name)}")
        if not 0 <= self.cause_noise < 1:
            raise ConfigError(f"cause_noise must be in [0, 1), got {self.cause_noise}")


@dataclasses.dataclass
class PickAndPlaceConfig(TaskConfig):
    """Attributes:
    seeds: scenes run at once, one per batch element: scene ``k`` is drawn from seed ``seed + k`` (``batch_size``
        does the same when ``seeds`` is 1).
    body: the arm and its hand (links ``ARM`` then ``FINGERS``); positions are in arm lengths (``length_unit``).
    proprio: the joint angles' pathway and reflex arc (the joint-angle arms' defaults, as ``affordances``).
    ie: the IE module's precision and orders (hand from angles; the IE arm's defaults).
    sight: the seen hand and ball.
    joint_limits: the prior that keeps the believed angles inside ``body``'s limits (``random_reach``'s 10).
    grasp, scene, plan: see :class:`GraspSettings`, :class:`SceneSettings`, :class:`PlanSettings`.
    """

    steps: int = 1500
    seeds: int = 1
    body: BodySettings = dataclasses.field(default_factory=lambda: BodySettings(links=hand_links(), length_unit=ARM_LENGTH))
    proprio: ProprioSettings = dataclasses.field(default_factory=ProprioSettings)
    ie: IELinkSettings = dataclasses.field(default_factory=IELinkSettings)
    sight: SightSettings = dataclasses.field(default_factory=SightSettings)
    joint_limits: JointLimitSettings = dataclasses.field(default_factory=lambda: JointLimitSettings(pi=10.0))
    grasp: GraspSettings = dataclasses.field(default_factory=GraspSettings)
    scene: SceneSettings = dataclasses.field(default_factory=SceneSettings)
    plan: PlanSettings = dataclasses.field(default_factory=PlanSettings)

    @property
    def scenes(self) -> int:
        """The batch, one agent per scene: ``seeds`` (or ``batch_size``, as for any task, when ``seeds`` is 1)."""
        return max(self.seeds, self.batch_size)

    def check(self) -> None:
        super().check()
        self.require_at_least(1, "seeds")
        if self.seeds > 1 and self.batch_size not in (1, self.seeds):
            raise ConfigError(f"batch_size: the batch is one scene per seed (seeds={self.seeds}); leave batch_size at 1")
        names = self.body.spec().names
        if list(names) != [*ARM, *FINGERS]:
            raise ConfigError(f"body.links must be the links {[*ARM, *FINGERS]} in this order, got {list(names)}")
