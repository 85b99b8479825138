"""A stick that a hand picks up by one end and carries: a tool with two ends around an :class:`~pcaif.ArmWorld`.

The stick is a rigid segment of length ``L``: its *near* end ``p`` is one of the arm plant's objects (it drifts, and
bounces in its box, as a linear object does), its far end (the *tip*) is ``p + L (cos α, sin α)`` with ``α`` the
stick's heading in the world. While free the stick keeps its heading. It is *grasped* at the end of the first step
whose hand point ``h`` (the end of ``hand_link``) lies within ``radius`` of the near end; from then on it is rigidly
held: the near end sits at the hand, ``p = h``, and the heading keeps the angle it had to the hand's orientation
``φ`` at the grasp, ``α = φ + δ`` with ``δ = α_grasp − φ_grasp`` (wrapped to ``(−π, π]``). It is never let go.
"""

from __future__ import annotations

import math

import torch

from .base import Observation, Plant
from .wrapper import ObservationWrapper

__all__ = ["ToolWorld"]


class ToolWorld(ObservationWrapper):
    """An arm plant with a stick (module docstring); everything else passes through to ``plant``.

    Observations added (noise-free; ``info`` holds the same): ``<name>_tip`` ``(B, 2)`` the far end, ``<name>_heading``
    ``(B, 1)`` the stick's heading ``α`` (radians) and ``held_<name>`` ``(B, 1)`` (1 once grasped). The near end is the
    plant's own observation ``<name>``.

    Args:
        plant: an :class:`~pcaif.ArmWorld` (or a wrapper of one) whose objects include the stick's near end ``name``.
        name: that object.
        length: ``L``; heading_deg: the initial ``α``.
        radius: the largest hand–near-end distance at which the stick is grasped.
        hand_link: the link whose end holds the stick (default the last).

    Raises:
        ValueError: unknown object, ``length`` or ``radius`` not > 0, a hand link out of range.
    """

    def __init__(self, plant: Plant, *, name: str, length: float, heading_deg: float, radius: float, hand_link: int = -1):
        super().__init__(plant)
        names = [s.name for s in plant.objects.specs]
        joints = plant.angles.shape[-1]
        if name not in names:
            raise ValueError(f"tool: unknown object '{name}' (objects: {names})")
        if not length > 0 or not radius > 0:
            raise ValueError(f"tool: length and radius must be > 0, got {length}, {radius}")
        if not -joints <= hand_link < joints:
            raise ValueError(f"tool: hand_link {hand_link} is not a link of this {joints}-link arm")
        self.name, self.index, self.length, self.radius = name, names.index(name), float(length), float(radius)
        self.hand_link = hand_link % joints
        self.initial_heading = math.radians(heading_deg)
        self.on_reset()

    def on_reset(self) -> None:
        opts = {"dtype": self.plant.angles.dtype, "device": self.plant.angles.device}
        self.held = torch.zeros(self.batch_size, dtype=torch.bool, device=opts["device"])
        self.heading = torch.full((self.batch_size,), self.initial_heading, **opts)
        self.offset = torch.zeros(self.batch_size, **opts)  # δ, the heading relative to the hand, set at the grasp

    def hand_orientation(self) -> torch.Tensor:
        """``φ`` ``(B,)``: the absolute orientation of the hand link (the sum of the angles of it and its ancestors)."""
        return self.plant.angles @ self.plant.ancestors[self.hand_link].to(self.plant.angles)

    def tip(self) -> torch.Tensor:
        """The far end ``(B, 2)``."""
        near = self.plant.objects.position[:, self.index]
        return near + self.length * torch.stack([self.heading.cos(), self.heading.sin()], dim=-1)

    def step(self, action: torch.Tensor | None = None) -> tuple[Observation, Observation]:
        _, info = self.plant.step(action)
        self._carry(info["ends"][:, self.hand_link])
        # observed again after the carry moved the stick: the noise of the plant's own observation is drawn and discarded
        return self.observe()

    def _carry(self, hand: torch.Tensor) -> None:
        """Grasp a free stick whose near end lies within ``radius`` of the hand ``(B, 2)``; move a held one with the hand."""
        objects, phi = self.plant.objects, self.hand_orientation()
        near = objects.position[:, self.index]
        grasped = ~self.held & ((near - hand).norm(dim=-1) <= self.radius)
        delta = torch.atan2(torch.sin(self.heading - phi), torch.cos(self.heading - phi))
        self.offset = torch.where(grasped, delta, self.offset)
        self.held = self.held | grasped
        self.heading = torch.where(self.held, phi + self.offset, self.heading)
        held = self.held.unsqueeze(-1)
        position, vel = objects.position.clone(), objects.vel.clone()
        position[:, self.index] = torch.where(held, hand.to(position), near)
        vel[:, self.index] = torch.where(held, torch.zeros_like(vel[:, self.index]), vel[:, self.index])
        objects.position, objects.vel = position, vel

    def added(self, info: Observation) -> Observation:
        return {
            f"{self.name}_tip": self.tip(),
            f"{self.name}_heading": self.heading.unsqueeze(-1),
            f"held_{self.name}": self.held.unsqueeze(-1).to(self.heading.dtype),
        }

    def extra_state(self) -> dict:
        return {"held": self.held.clone(), "heading": self.heading.clone(), "offset": self.offset.clone()}

    def load_extra_state(self, state: dict) -> None:
        self.held, self.heading, self.offset = state["held"].clone(), state["heading"].clone(), state["offset"].clone()
