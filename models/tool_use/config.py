"""The settings of ``tool_use``: the arm, the stick, the ball, the virtual level and the plan."""

from __future__ import annotations

import dataclasses

from pcaif.bodies import BodySettings, ProprioSettings
from pcaif.bodies.ie_arm import AttractorSettings, IELinkSettings, VisionSettings, ie_proprio
from pcaif.config import ConfigError, TaskConfig
from pcaif.core.settings import IntegratorSettings, Settings
from pcaif.hybrid import PlanSettings as HybridPlanSettings

ARM = ("trunk", "shoulder", "elbow", "wrist")  #: the arm's links; the hand is the wrist's end


JOINT_LIMIT_DEG = 360.0  #: every joint turns a full turn either way (the reference's joints are free)


def _arm() -> BodySettings:
    """The 4-DoF arm 100/140/180/80 from (−40°, 0, 0, 0) (the reference code's 4.3), its joints within ±360°."""
    limits = [-JOINT_LIMIT_DEG, JOINT_LIMIT_DEG]
    links = [
        {"name": name, "parent": k - 1, "length": length, "init_deg": init, "limits_deg": limits}
        for k, (name, length, init) in enumerate(zip(ARM, [100.0, 140.0, 180.0, 80.0], [-40.0, 0.0, 0.0, 0.0], strict=True))
    ]
    return BodySettings(links=links)


def _box(value: list[float], name: str) -> None:
    if len(value) != 4 or not (value[0] < value[2] and value[1] < value[3]):
        raise ConfigError(f"{name} must be [xmin, ymin, xmax, ymax] with min < max, got {value}")


@dataclasses.dataclass
class ToolSettings(Settings):
    """The stick (the plant's :class:`~pcaif.plants.ToolWorld`) and the agent's virtual level for it.

    Attributes:
        length: the stick's length; heading_deg: its initial heading.
        start: its near end (the end to grasp); speed: its drift (units a step), in a direction each scene draws
            uniformly; box: ``[xmin, ymin, xmax, ymax]`` its near end bounces in (inside the hand's reach, so that the
            near end stays graspable).
        grasp_radius: the hand grasps the stick when its near end is this close (the reference code's 15).
        init_length: the agent's initial belief about the length.
        pi_vision: ``Π`` of the stick's ends and the ball seen by the pathways that hold the tool (model units; the
            positions' order, their velocities get ``vision.pi_objects_vel``).
        pi_dynamics: ``Πₓ`` of the tool's ``[θ, l]`` (their "no motion" prior, and the ball pathway keeping the tool's).
        keep_gain: the gain at which the ball pathway keeps the tool pathway's ``[θ, l]`` (the reference's ``f_int``).
        hold_gain, pi_hold: the ``hold`` level's intention: the tool pathway's angles toward the real arm's (so that
            its ``θ`` is the angle at which the real hand holds the stick), at this gain, and their ``Πₓ``.
        pi_orientation_norm: ``Π`` of the constraint that every frame's orientation is a unit vector
            (:class:`~pcaif.hierarchy.tools.OrientationNorm`), in the body's and the virtual extrinsic units.
    """

    length: float = 200.0
    heading_deg: float = 30.0
    start: list[float] = dataclasses.field(default_factory=lambda: [350.0, 300.0])
    speed: float = 0.5
    box: list[float] = dataclasses.field(default_factory=lambda: [100.0, 50.0, 375.0, 325.0])
    grasp_radius: float = 15.0
    init_length: float = 120.0
    pi_vision: float = 1.0
    pi_dynamics: float = 1.0
    keep_gain: float = 0.5
    hold_gain: float = 0.5
    pi_hold: float = 1.0
    pi_orientation_norm: float = 3.0

    def check(self) -> None:
        self.require_positive("length", "grasp_radius", "init_length", "pi_vision", "pi_dynamics", "keep_gain")
        self.require_positive("hold_gain", "pi_hold", "pi_orientation_norm")
        self.require_nonnegative("speed")
        self.require_length(2, "start")
        _box(self.box, "tool.box")


@dataclasses.dataclass
class SceneSettings(Settings):
    """The ball.

    Attributes:
        ball_start: where it starts; ball_speed: units a step, in a direction each scene draws uniformly;
            ball_box: ``[xmin, ymin, xmax, ymax]`` it bounces in: 300 to 594 from the base, inside the reach of the arm and
                the stick (700) and away from the base, where the tip can only reach a ball by folding the arm.
        ball_radius: its size (drawing only).
        reach_radius: the stick's tip within this of the ball counts as reached (``steps_to_ball``; the discrete
            model's ``tip`` outcome).
        last_steps: the steps at the end of the run that ``mean_tip_ball_dist_last500`` averages over.
    """

    ball_start: list[float] = dataclasses.field(default_factory=lambda: [-300.0, 300.0])
    ball_speed: float = 1.0
    ball_box: list[float] = dataclasses.field(default_factory=lambda: [-350.0, 300.0, 350.0, 480.0])
    ball_radius: float = 24.0
    reach_radius: float = 30.0
    last_steps: int = 500

    def check(self) -> None:
        self.require_length(2, "ball_start")
        self.require_nonnegative("ball_speed")
        self.require_positive("ball_radius", "reach_radius")
        self.require_at_least(1, "last_steps")
        _box(self.ball_box, "scene.ball_box")


@dataclasses.dataclass
class PlanSettings(HybridPlanSettings):
    """The hybrid levels and the discrete model above them (:mod:`.discrete`): the library's
    :class:`~pcaif.hybrid.PlanSettings` (``reach_gain``: toward the tool pathway's hand and the ball pathway's;
    ``arrive``: a period bringing the held stick's tip toward the ball gets it there) and this task's own.

    Attributes:
        grasp: the discrete model's probability that a period of reaching for the stick grasps it.
        cause_noise: probability mass of each hybrid cause's ``A⁽ⁱ⁾`` spread over the other intentions (small: an
            intention left on at ``p`` toward a target ``d`` away pulls the hand off by about ``p d``).
        tip_preference: ``C`` of the stick's tip at the ball.
    """

    grasp: float = 0.2
    cause_noise: float = 0.01
    tip_preference: float = 4.0

    def check(self) -> None:
        super().check()
        self.require_probability("grasp")
        self.require_noise("cause_noise")


@dataclasses.dataclass
class ToolUseConfig(TaskConfig):
    """Attributes:
    seeds: scenes run at once, one per batch element: scene ``k`` draws its directions from seed ``seed + k``
        (``batch_size`` does the same when ``seeds`` is 1).
    integrator: two substeps a plant step (the stick's virtual level, 1.6 links long, makes the explicit step at
        ``dt = 0.3`` ring).
    body: the arm (links ``ARM``).
    proprio, ie, vision, attractor: the IE arm's pathways and precisions (:mod:`pcaif.bodies.ie_arm`'s defaults).
    tool, scene, plan: see :class:`ToolSettings`, :class:`SceneSettings`, :class:`PlanSettings`.
    """

    steps: int = 1500
    seeds: int = 1
    integrator: IntegratorSettings = dataclasses.field(default_factory=lambda: IntegratorSettings(substeps=2))
    body: BodySettings = dataclasses.field(default_factory=_arm)
    proprio: ProprioSettings = dataclasses.field(default_factory=ie_proprio)
    ie: IELinkSettings = dataclasses.field(default_factory=IELinkSettings)
    vision: VisionSettings = dataclasses.field(default_factory=VisionSettings)
    attractor: AttractorSettings = dataclasses.field(default_factory=AttractorSettings)
    tool: ToolSettings = dataclasses.field(default_factory=ToolSettings)
    scene: SceneSettings = dataclasses.field(default_factory=SceneSettings)
    plan: PlanSettings = dataclasses.field(default_factory=PlanSettings)

    @property
    def scenes(self) -> int:
        """The batch: one agent per scene (``seeds``, or ``batch_size`` scenes from ``seed`` on when ``seeds`` is 1)."""
        return self.seeds if self.seeds > 1 else self.batch_size

    def check(self) -> None:
        super().check()
        self.require_at_least(1, "seeds")
        if self.batch_size not in (1, self.seeds) and self.seeds > 1:
            raise ConfigError(f"batch_size: the batch is one scene per seed (seeds={self.seeds}); leave batch_size at 1")
        if list(self.body.spec().names) != list(ARM):
            raise ConfigError(f"body.links must be the chain {list(ARM)}, got {list(self.body.spec().names)}")
        box, start = self.tool.box, self.tool.start
        if not (box[0] <= start[0] <= box[2] and box[1] <= start[1] <= box[3]):
            raise ConfigError(f"tool.start {start} lies outside tool.box {box}")
        box, start = self.scene.ball_box, self.scene.ball_start
        if not (box[0] <= start[0] <= box[2] and box[1] <= start[1] <= box[3]):
            raise ConfigError(f"scene.ball_start {start} lies outside scene.ball_box {box}")
