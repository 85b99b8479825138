"""The generative process of ``sequence``: an arm among static targets, one moved mid-task, with a contact memory."""

from __future__ import annotations

import torch

from pcaif import (
    ArmWorld,
    ObjectSpec,
)
from pcaif.bodies import proprio_noise
from pcaif.plants import Observation, PlantWrapper

from .config import SequenceConfig
from .model import TARGETS

NEVER = -(10**9)  #: "no touch yet" in the contact memory


class SequenceWorld(PlantWrapper):
    """Generative process: an :class:`~pcaif.ArmWorld` with static targets, one of them moved at ``move_step``.

    Adds ``contact`` ``(B, 1)``: the target touched most recently within the last ``hold`` steps
    (1–3; 0 = none), a contact sensor with a memory, so that a reading once a window sees brief touches.
    """

    def __init__(self, world: ArmWorld, move: tuple[int, int, list[float]], hold: int):
        super().__init__(world)
        self.hold = hold
        self.move_index, self.move_step, self.moved_to = move
        self.t = 0

    def _with_contact(self, obs: Observation) -> Observation:
        touched = torch.cat([obs[f"touch_{k}"] for k in TARGETS], -1) > 0.5  # (B, 3)
        self.last_touch = torch.where(touched, torch.full_like(self.last_touch, self.t), self.last_touch)
        recent = (self.t - self.last_touch) < self.hold
        latest = torch.where(recent, self.last_touch, torch.full_like(self.last_touch, NEVER)).argmax(-1) + 1
        obs["contact"] = torch.where(recent.any(-1), latest, 0).unsqueeze(-1).to(obs["hand"].dtype)
        return obs

    def reset(self, seed: int | None = None) -> Observation:
        self.t = 0
        obs = self.plant.reset(seed)
        self.last_touch = torch.full((self.batch_size, len(TARGETS)), NEVER, dtype=torch.long, device=obs["hand"].device)
        return self._with_contact(obs)

    def step(self, action: torch.Tensor | None = None) -> tuple[Observation, Observation]:
        if self.t == self.move_step:
            positions = self.plant.objects.position
            positions[:, self.move_index] = torch.tensor(self.moved_to).to(positions)
        self.t += 1
        obs, info = self.plant.step(action)
        obs = self._with_contact(obs)
        return obs, dict(info, contact=obs["contact"])

    def contact(self) -> torch.Tensor:
        """``(B,)`` the contact outcome the agent sees at this step."""
        return self.plant.last_observation["contact"][:, 0].long()

    def extra_state(self) -> dict:
        return {"t": self.t, "last_touch": self.last_touch.clone()}

    def load_extra_state(self, state: dict) -> None:
        self.t, self.last_touch = state["t"], state["last_touch"].clone()


def sequence_world(cfg: SequenceConfig) -> SequenceWorld:
    """The arm among the three targets (jittered by ``start_jitter``), wrapped in :class:`SequenceWorld`."""
    objects = [
        ObjectSpec(k, "ball", "static", getattr(cfg, k), start_jitter=cfg.start_jitter, size=cfg.touch_radius / 2)
        for k in TARGETS
    ]
    world = ArmWorld(
        cfg.lengths,
        cfg.arm_init_deg,
        dt=cfg.dt,
        objects=objects,
        touch_radius=cfg.touch_radius,
        noise=proprio_noise(cfg.proprio),
        batch_size=cfg.batch_size,
        device=cfg.device,
    )
    return SequenceWorld(world, (cfg.move_target - 1, cfg.move_step, cfg.moved_to), cfg.window)
