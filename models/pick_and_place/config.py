"""The settings of ``pick_and_place``: the arm and its hand, the scene, the grasp rule and the plan."""

from __future__ import annotations

import dataclasses

from pcaif.bodies import BodySettings, ProprioSettings
from pcaif.bodies.ie_arm import AttractorSettings, IELinkSettings, JointLimitSettings, PostureSettings, VisionSettings
from pcaif.config import ConfigError, TaskConfig
from pcaif.core.settings import Settings
from pcaif.hybrid import PlanSettings as HybridPlanSettings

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
class PlanSettings(HybridPlanSettings):
    """The hybrid levels and the discrete model above them (:mod:`.discrete`): the library's
    :class:`~pcaif.hybrid.PlanSettings` and this task's own.

    Attributes:
        reach_speed: the cap of the reach intentions (arm lengths per unit time, :class:`~pcaif.hybrid.HybridLevel`'s
            ``max_speed``).
        grip_gain: ``λ_int`` of the fingers' intentions (open, closed): 2, so that a closing is shorter than most
            passes of the ball through the grasp radius.
        grasp_success: the discrete model's probability that closing the open hand at the ball picks it.
        cause_noise: probability mass of each hybrid cause's ``A⁽ⁱ⁾`` spread over the other intentions.
        placed_preference: ``C`` of the ball placed (free: 0).
    """

    reach_speed: float = 0.2
    grip_gain: float = 2.0
    grasp_success: float = 0.9
    cause_noise: float = 0.02
    placed_preference: float = 4.0

    def check(self) -> None:
        super().check()
        self.require_positive("reach_speed", "grip_gain")
        self.require_probability("grasp_success")
        self.require_noise("cause_noise")


@dataclasses.dataclass
class PickAndPlaceConfig(TaskConfig):
    """Attributes:
    seeds: scenes run at once, one per batch element: scene ``k`` is drawn from seed ``seed + k`` (``batch_size``
        does the same when ``seeds`` is 1).
    body: the arm and its hand (links ``ARM`` then ``FINGERS``); positions are in arm lengths (``length_unit``).
    proprio: the joint angles' pathway and reflex arc (the joint-angle arms' defaults, as ``affordances``).
    ie: the IE module's precision and orders (hand from angles; the IE arm's defaults).
    vision: the seen hand (``pi_links``) and ball (``pi_objects``, ``pi_objects_vel``), in arm lengths (the IE arm's).
    attractor: ``Πₓ`` of the self's hand (``pi``: the reach intentions) and of every entry no intention moves (``pi_free``:
        "no motion"), the IE arm's; posture: ``pi_dynamics``, ``Πₓ`` of the self's fingers (the grip intentions).
    joint_limits: the prior that keeps the believed angles inside ``body``'s limits (``random_reach``'s 10).
    grasp, scene, plan: see :class:`GraspSettings`, :class:`SceneSettings`, :class:`PlanSettings`.
    """

    steps: int = 1500
    seeds: int = 1
    body: BodySettings = dataclasses.field(default_factory=lambda: BodySettings(links=hand_links(), length_unit=ARM_LENGTH))
    proprio: ProprioSettings = dataclasses.field(default_factory=ProprioSettings)
    ie: IELinkSettings = dataclasses.field(default_factory=IELinkSettings)
    vision: VisionSettings = dataclasses.field(default_factory=VisionSettings)
    attractor: AttractorSettings = dataclasses.field(default_factory=AttractorSettings)
    posture: PostureSettings = dataclasses.field(default_factory=PostureSettings)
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
