"""``affordances``: touch a moving ball, then track a moving square (``fig:example_modulation``).

Described in ``docs/tasks.md``.
"""

from __future__ import annotations

import dataclasses

import torch

from pcaif import (
    Agent,
    ArmWorld,
    Likelihood,
    ObjectSpec,
    Precision,
    Prior,
    Sensor,
    SensorMap,
    Unit,
)
from pcaif.bodies import proprio_noise, proprio_pathway
from pcaif.bodies.arm import HandPositions
from pcaif.bodies.touch import TouchSettings, touch_unit
from pcaif.config import ConfigError
from pcaif.core import copy_intentions
from pcaif.plotting import Curve, Panel, joint_arm_scene, panel_figure
from pcaif.rollout import section

from ._common import ArmTask, ArmTaskConfig

OBJECTS = ("ball", "square")  #: entity 1 and 2 of the factorised hidden states


@dataclasses.dataclass
class AffordancesConfig(ArmTaskConfig):
    """Attributes:
    lengths, arm_init_deg, limits_deg: the arm.
    ball_start, ball_velocity, square_start, square_velocity: straight-line motion (units a step).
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


class AffordancesTask(ArmTask):
    name = "affordances"
    summary = "3-DoF arm: touch a moving ball, then track a moving square (fig:example_modulation)"
    config_cls = AffordancesConfig

    def build(self):
        cfg = self.cfg
        scale = float(sum(cfg.lengths))
        arm, proprio_sensor, action_map = arm_unit(cfg, scale)
        sensors = [
            proprio_sensor,
            Sensor(["hand", *OBJECTS], "arm", "vision", scale=1 / scale, stack=True),
            Sensor("touch_ball", "touch", "touch"),
        ]
        agent = Agent(
            [arm, touch_unit(cfg.touch, cfg.batch_size)],
            dt=cfg.dt,
            sensors=SensorMap(sensors),
            action_map=action_map,
            dt_action=cfg.proprio.dt_action,
        )
        return agent, scene_plant(cfg)

    @staticmethod
    def _distances(info):
        return {name: (info["hand"] - info[name]).norm(dim=-1) for name in OBJECTS}  # each (..., B)

    def step_metrics(self, t, out, obs, info):
        return {f"hand_{k}_dist": v for k, v in self._distances(info).items()}

    def metrics(self, data):
        info = section(data, "info")
        dist = self._distances(info)  # (T, B)
        touched = dist["ball"] < self.cfg.touch_radius
        first = torch.where(touched.any(0), touched.int().argmax(0), torch.full(touched.shape[1:], -1))
        last50 = dist["square"][-50:].mean(0)  # (B,)
        return {
            "ball_touched_step": int(first.max()) if (first >= 0).all() else -1,
            "ball_touched_fraction": float((first >= 0).float().mean()),
            "mean_hand_square_dist_last50": float(last50.mean()),
            "max_hand_square_dist_last50": float(dist["square"][-50:].max()),
        }

    def plot(self, data, out_dir):
        info, causes, mu = section(data, "info"), data["mu_v/arm"][:, 0, 0], data["mu_x/arm"][:, 0, 0]  # (T, M), (T, N, J)
        dist = self._distances(info)
        panels = [
            Panel(
                "distance",
                [Curve("|hand − ball|", dist["ball"][:, 0]), Curve("|hand − square|", dist["square"][:, 0])],
                hlines=[self.cfg.touch_radius],
            ),
            Panel("hidden causes", [Curve(f"μ_v,{name}", causes[:, m]) for m, name in enumerate(OBJECTS)]),
            Panel(
                "attractors",
                [
                    Curve(f"e_i,{name} (joint 1, deg)", torch.rad2deg(mu[:, m + 1, 0] - mu[:, 0, 0]))
                    for m, name in enumerate(OBJECTS)
                ],
            ),
            Panel("touch", [Curve("o_t", info["touch_ball"][:, 0, 0]), Curve("μ_t", data["mu_x/touch"][:, 0, 0, 0], "--")]),
        ]
        return [panel_figure(out_dir, "affordances.png", panels, figsize=(7, 9))]

    def scene(self, data, t):
        r = self.cfg.touch_radius / 2
        objects = [(data["info/ball"][t, 0], "ball", r, "tab:red"), (data["info/square"][t, 0], "square", r, "tab:gray")]
        return joint_arm_scene(data, t, self.cfg.lengths, entities=3, objects=objects)


def arm_unit(cfg: AffordancesConfig, scale: float):
    """The factorised arm unit (self, ball, square) with its proprioceptive pathway."""
    joints, entities = len(cfg.lengths), 1 + len(OBJECTS)
    proprio, proprio_sensor, action_map = proprio_pathway(cfg.proprio, cfg.dt, "arm", joints)
    # one visual modality with an entity axis: the hand (entity 0) and the objects
    vision = Likelihood(HandPositions(torch.tensor(cfg.lengths), scale), Precision(cfg.pi_visual, name="arm/vision"))
    arm = Unit(
        "arm",
        (entities, joints),
        orders=2,
        init_state=torch.deg2rad(torch.tensor(cfg.arm_init_deg)).expand(entities, joints),
        dynamics=copy_intentions(entities, joints, [1 + i for i in range(len(OBJECTS))]),
        dynamics_precision=Precision(cfg.pi_dynamics, name="arm/dynamics"),
        likelihoods={"proprio": proprio, "vision": vision},
        cause_shape=(len(OBJECTS),),
        init_cause=torch.tensor([1.0, 0.0]),
        prior_v=Prior(Precision(cfg.touch.pi_cause_prior, name="arm/prior_v"), mean=cfg.touch.cause_prior()),
        cause_rate=cfg.cause_rate,
        batch_size=cfg.batch_size,
    )
    return arm, proprio_sensor, action_map


def scene_plant(cfg: AffordancesConfig) -> ArmWorld:
    """The arm with the ball and the square moving in straight lines."""
    size = cfg.touch_radius / 2
    objects = [
        ObjectSpec("ball", "ball", "linear", cfg.ball_start, cfg.ball_velocity, cfg.start_jitter, size=size),
        ObjectSpec("square", "square", "linear", cfg.square_start, cfg.square_velocity, cfg.start_jitter, size=size),
    ]
    noise = proprio_noise(cfg.proprio)
    if cfg.noise_visual > 0:
        noise.update({k: cfg.noise_visual for k in ("hand", *OBJECTS)})
    return ArmWorld(
        cfg.lengths,
        cfg.arm_init_deg,
        limits_deg=cfg.limits_deg,
        dt=cfg.dt,
        objects=objects,
        touch_radius=cfg.touch_radius,
        noise=noise,
        batch_size=cfg.batch_size,
        device=cfg.device,
    )
