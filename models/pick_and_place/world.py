"""The generative process of ``pick_and_place``: the arm and its hand, a ball bouncing in a box, a goal.

The plant is an :class:`~pcaif.ArmWorld` (the 8-link tree of the arm and its fingers) inside a
:class:`~pcaif.plants.GraspWorld` (the grasp rule), inside :class:`PickAndPlaceWorld`, which adds what the
discrete model observes: touch, the hand at the goal, and the ball's state.
"""

from __future__ import annotations

import math

import torch

from pcaif import ArmWorld, ObjectSpec
from pcaif.bodies import proprio_noise
from pcaif.plants import GraspWorld, Observation, ObservationWrapper

from .config import FINGERS, PickAndPlaceConfig

FREE, HELD, PLACED = 0, 1, 2  #: the ball's states (the ``ball`` outcome of the discrete model)
#: the hand is at the goal within this fraction of ``place_radius``: the ball it lets go of a few steps later, the
#: arm still moving, lands within ``place_radius``
AT_GOAL = 0.5


def ball_starts(cfg: PickAndPlaceConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """``(start, velocity)`` ``(S, 2)`` of every scene: scene ``k`` draws its start uniformly in the box (less the
    ball's radius) and its direction uniformly, from a generator seeded with ``seed + k``."""
    lo, hi = _bounds(cfg)
    starts, velocities = [], []
    for k in range(cfg.scenes):
        gen = torch.Generator().manual_seed(cfg.seed + k)
        u = torch.rand(2, generator=gen, dtype=torch.float64)
        heading = 2 * math.pi * float(torch.rand((), generator=gen, dtype=torch.float64))
        starts.append(lo + u * (hi - lo))
        velocities.append(cfg.scene.ball_speed * torch.tensor([math.cos(heading), math.sin(heading)], dtype=torch.float64))
    return torch.stack(starts), torch.stack(velocities)


def _bounds(cfg: PickAndPlaceConfig) -> tuple[torch.Tensor, torch.Tensor]:
    box, r = torch.tensor(cfg.scene.box, dtype=torch.float64), cfg.scene.ball_radius
    return box[:2] + r, box[2:] - r


class PickAndPlaceWorld(ObservationWrapper):
    """Adds, each ``(B, 1)``: ``goal`` ``(B, 2)``; ``touch`` (1 when the ball is within the grasp radius of the
    hand); ``at_goal`` (the hand within ``AT_GOAL · place_radius`` of the goal); ``ball_state`` (``FREE``, ``HELD`` or
    ``PLACED``: at rest within ``place_radius`` of the goal after a release)."""

    def __init__(self, plant: GraspWorld, goal: list[float], place_radius: float):
        super().__init__(plant)
        self.goal = torch.as_tensor(goal, dtype=plant.angles.dtype, device=plant.angles.device)
        self.place_radius = place_radius

    def added(self, info: Observation) -> Observation:
        hand, ball = info["grasp"], info["ball"]
        goal = self.goal.expand_as(hand)
        near = (ball - goal).norm(dim=-1, keepdim=True) <= self.place_radius
        state = torch.where(info["held_ball"] > 0, HELD, torch.where((info["resting_ball"] > 0) & near, PLACED, FREE))
        return {
            "goal": goal,
            "touch": ((hand - ball).norm(dim=-1, keepdim=True) <= self.plant.radius).to(hand.dtype),
            "at_goal": ((hand - goal).norm(dim=-1, keepdim=True) <= AT_GOAL * self.place_radius).to(hand.dtype),
            "ball_state": state.to(hand.dtype),
        }

    def outcomes(self) -> dict[str, torch.Tensor]:
        """The discrete outcomes ``(B,)`` of the latest observation: ``touch``, ``at_goal``, ``ball``."""
        obs = self.last_observation
        return {
            "touch": obs["touch"][:, 0].long(),
            "at_goal": obs["at_goal"][:, 0].long(),
            "ball": obs["ball_state"][:, 0].long(),
        }


def pick_and_place_world(cfg: PickAndPlaceConfig) -> PickAndPlaceWorld:
    """The arm (from ``body.init_deg``), the ball of every scene (:func:`ball_starts`) and the goal."""
    body = cfg.body.spec()
    start, velocity = ball_starts(cfg)
    lo, hi = _bounds(cfg)
    ball = ObjectSpec(
        "ball",
        "ball",
        "linear",
        start.tolist(),
        velocity.tolist(),
        bounds=[*lo.tolist(), *hi.tolist()],
        size=cfg.scene.ball_radius,
    )
    arm = ArmWorld.from_body(
        body, dt=cfg.dt, objects=[ball], noise=proprio_noise(cfg.proprio), batch_size=cfg.scenes, device=cfg.device
    )
    fingers = [body.names.index(f) for f in FINGERS]
    grasp = GraspWorld(
        arm,
        hand_link=body.names.index("wrist"),
        grip_joints=fingers,
        open_deg=cfg.grasp.open_deg,
        closed_deg=cfg.grasp.closed_deg,
        radius=cfg.grasp.radius,
        closed_at=cfg.grasp.closed_at,
    )
    return PickAndPlaceWorld(grasp, cfg.scene.goal, cfg.scene.place_radius)
