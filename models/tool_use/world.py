"""The generative process of ``tool_use``: the 4-DoF arm, a drifting stick it can pick up by its near end, a ball.

The plant is an :class:`~pcaif.ArmWorld` (the arm; the stick's near end and the ball are its objects) inside a
:class:`~pcaif.plants.ToolWorld` (the stick's far end, the grasp and the carry), inside :class:`ToolUseWorld`, which
adds what the discrete model observes: the stick held, and its tip at the ball.
"""

from __future__ import annotations

import math

import torch

from pcaif import ArmWorld, ObjectSpec
from pcaif.bodies import proprio_noise
from pcaif.plants import Observation, ObservationWrapper
from pcaif.plants.tool import ToolWorld

from .config import ToolUseConfig

TOOL = "stick"  #: the stick's name in the plant: ``stick`` (near end), ``stick_tip``, ``held_stick``


def directions(cfg: ToolUseConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """``(stick, ball)`` velocities ``(S, 2)`` of every scene: scene ``k`` draws both headings uniformly from a generator
    seeded with ``seed + k``."""
    stick, ball = [], []
    for k in range(cfg.scenes):
        gen = torch.Generator().manual_seed(cfg.seed + k)
        a, b = (2 * math.pi * torch.rand(2, generator=gen, dtype=torch.float64)).tolist()
        stick.append([cfg.tool.speed * math.cos(a), cfg.tool.speed * math.sin(a)])
        ball.append([cfg.scene.ball_speed * math.cos(b), cfg.scene.ball_speed * math.sin(b)])
    return torch.tensor(stick, dtype=torch.float64), torch.tensor(ball, dtype=torch.float64)


class ToolUseWorld(ObservationWrapper):
    """Adds, each ``(B, 1)``: ``grasped`` (the stick held) and ``tip_at_ball`` (its tip within ``reach_radius`` of the
    ball); the discrete outcomes of :meth:`outcomes`."""

    def __init__(self, plant: ToolWorld, reach_radius: float):
        super().__init__(plant)
        self.reach_radius = reach_radius

    def added(self, info: Observation) -> Observation:
        tip, ball = info[f"{TOOL}_tip"], info["ball"]
        return {
            "grasped": info[f"held_{TOOL}"],
            "tip_at_ball": ((tip - ball).norm(dim=-1, keepdim=True) <= self.reach_radius).to(tip.dtype),
        }

    def outcomes(self) -> dict[str, torch.Tensor]:
        """The discrete outcomes ``(B,)`` of the latest observation: ``grasped``, ``tip``."""
        obs = self.last_observation
        return {"grasped": obs["grasped"][:, 0].long(), "tip": obs["tip_at_ball"][:, 0].long()}


def tool_use_world(cfg: ToolUseConfig) -> ToolUseWorld:
    """The arm (from ``body.init_deg``), the stick and the ball of every scene (:func:`directions`)."""
    stick_velocity, ball_velocity = directions(cfg)
    objects = [
        ObjectSpec(TOOL, "square", "linear", cfg.tool.start, stick_velocity.tolist(), bounds=cfg.tool.box, size=8.0),
        ObjectSpec(
            "ball",
            "ball",
            "linear",
            cfg.scene.ball_start,
            ball_velocity.tolist(),
            bounds=cfg.scene.ball_box,
            size=cfg.scene.ball_radius,
        ),
    ]
    arm = ArmWorld.from_body(
        cfg.body.spec(), dt=cfg.dt, objects=objects, noise=proprio_noise(cfg.proprio), batch_size=cfg.scenes, device=cfg.device
    )
    tool = ToolWorld(arm, name=TOOL, length=cfg.tool.length, heading_deg=cfg.tool.heading_deg, radius=cfg.tool.grasp_radius)
    return ToolUseWorld(tool, cfg.scene.reach_radius)
