"""The generative process of ``dynamic_inference``: a 1-DoF arm steered toward one of two moving objects in turn."""

from __future__ import annotations

import torch

from pcaif import ArmWorld, ObjectSpec
from pcaif.bodies import plant_noise
from pcaif.plants import Observation, PlantWrapper

from .._common import walls
from .config import OBJECT_SIZE, OBJECTS, DynamicInferenceConfig


class DrivenArm(PlantWrapper):
    """Generative process: an :class:`~pcaif.ArmWorld` whose joint is steered toward a scheduled object.

    The command is ``a = gain · wrap(φ − θ)`` with ``φ`` the polar angle of the followed object and
    ``wrap`` into ``(−π, π]``; the agent's own action is ignored. The followed object starts as
    ``objects[0]`` and alternates at each of ``switch_steps``. ``info`` adds ``followed`` ``(B, 1)``, the
    index of the object steered toward in that step.
    """

    def __init__(self, world: ArmWorld, objects: tuple[str, ...], switch_steps: list[int], gain: float):
        super().__init__(world)
        self.objects, self.switch_steps, self.gain = objects, sorted(switch_steps), gain
        self.t = 0

    def followed(self, t: int) -> int:
        return sum(t >= s for s in self.switch_steps) % len(self.objects)

    def reset(self, seed: int | None = None) -> Observation:
        self.t = 0
        return self.plant.reset(seed)

    def step(self, action: torch.Tensor | None = None) -> tuple[Observation, Observation]:
        index = self.followed(self.t)
        target = self.plant.objects.position[:, index]  # (B, 2)
        error = torch.atan2(target[:, 1], target[:, 0]) - self.plant.angles[:, 0]
        wrapped = torch.atan2(torch.sin(error), torch.cos(error))
        obs, info = self.plant.step((self.gain * wrapped).unsqueeze(-1))
        info = dict(info, followed=torch.full((self.batch_size, 1), float(index), dtype=obs["hand"].dtype))
        self.t += 1
        return obs, info

    def extra_state(self) -> dict:
        return {"t": self.t}

    def load_extra_state(self, state: dict) -> None:
        self.t = state["t"]


def driven_arm(cfg: DynamicInferenceConfig) -> DrivenArm:
    """The arm with the ball and the square moving in straight lines, bouncing off the workspace's walls, wrapped in
    :class:`DrivenArm`."""
    size = OBJECT_SIZE
    box = walls(cfg.workspace, size)
    objects = [
        ObjectSpec("ball", "ball", "linear", cfg.ball_start, cfg.ball_velocity, cfg.start_jitter, box, size=size),
        ObjectSpec("square", "square", "linear", cfg.square_start, cfg.square_velocity, cfg.start_jitter, box, size=size),
    ]
    noise = plant_noise(cfg.proprio, cfg.noise_visual, ("hand", *OBJECTS))
    world = ArmWorld(
        [cfg.length],
        [cfg.arm_init_deg],
        dt=cfg.dt,
        objects=objects,
        noise=noise,
        batch_size=cfg.batch_size,
        device=cfg.device,
    )
    return DrivenArm(world, OBJECTS, cfg.switch_steps, cfg.drive_gain)
