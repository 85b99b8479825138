"""A hand that grasps, carries and releases objects: a grasp rule around an :class:`~pcaif.ArmWorld`.

The grip's *closure* ``c ∈ [0, 1]`` is how far the grip joints have moved from their open angles toward their
closed ones, ``c = mean_j clip((θ_j − θ_open,j) / (θ_closed,j − θ_open,j), 0, 1)``; the grip is closed when
``c ≥ c*``. A free object is *grasped* at the step the grip closes (``c`` crosses ``c*`` from below) while the
object lies within ``radius`` of the hand (the end of ``hand_link``): a closed hand that arrives at an object
does not grasp it. A held object sits at the hand and moves with it; it is *released* when the grip opens
(``c < c*``; the object is at the hand at the end of that step) and then lies at rest where it was let go until it
is grasped again.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from .base import Observation, Plant
from .wrapper import ObservationWrapper

__all__ = ["GraspWorld"]


class GraspWorld(ObservationWrapper):
    """An arm plant whose hand grasps objects (module docstring); everything else passes through to ``plant``.

    Observations added (each ``(B, 1)`` unless said): ``grip`` the closure ``c``; ``grasp`` ``(B, 2)`` the hand
    point (the end of ``hand_link``); per object ``held_<name>`` (1 while held) and ``resting_<name>`` (1 while
    it lies where a release left it). ``info`` holds the same, noise-free.

    Args:
        plant: an :class:`~pcaif.ArmWorld` (or a wrapper of one): ``angles`` ``(B, J)``, ``objects`` and
            ``observe()``.
        hand_link: the link whose end holds the objects.
        grip_joints: the joints of the fingers; open_deg, closed_deg: their open and closed angles (degrees).
        radius: the largest hand–object distance at which closing the grip grasps the object.
        closed_at: ``c*``.
        objects: the names of the objects that can be grasped (default: all of them).

    Raises:
        ValueError: a joint or link out of range, open and closed angles of the wrong length or equal for a
            joint, ``radius <= 0``, ``closed_at`` outside ``(0, 1]`` or an unknown object.
    """

    def __init__(
        self,
        plant: Plant,
        *,
        hand_link: int,
        grip_joints: Sequence[int],
        open_deg: Sequence[float],
        closed_deg: Sequence[float],
        radius: float,
        closed_at: float = 0.8,
        objects: Sequence[str] | None = None,
    ):
        super().__init__(plant)
        joints = plant.angles.shape[-1]
        names = [s.name for s in plant.objects.specs]
        objects = names if objects is None else list(objects)
        open_deg, closed_deg = list(open_deg), list(closed_deg)
        if not -joints <= hand_link < joints or not grip_joints or any(not 0 <= j < joints for j in grip_joints):
            raise ValueError(
                f"grasp: hand_link {hand_link} and grip_joints {list(grip_joints)} must be joints of this {joints}-joint arm"
            )
        if len(open_deg) != len(grip_joints) or len(closed_deg) != len(grip_joints):
            raise ValueError(f"grasp: open_deg and closed_deg need one angle per grip joint ({len(grip_joints)})")
        if any(o == c for o, c in zip(open_deg, closed_deg, strict=True)):
            raise ValueError(f"grasp: each grip joint needs different open and closed angles, got {open_deg}, {closed_deg}")
        if not radius > 0 or not 0 < closed_at <= 1:
            raise ValueError(f"grasp: radius must be > 0 and closed_at in (0, 1], got {radius}, {closed_at}")
        unknown = [o for o in objects if o not in names]
        if unknown:
            raise ValueError(f"grasp: unknown objects {unknown} (objects: {names})")
        opts = {"dtype": plant.angles.dtype, "device": plant.angles.device}
        self.hand_link, self.radius, self.closed_at = hand_link % joints, radius, closed_at
        self.grip_joints = torch.tensor(list(grip_joints), device=opts["device"])
        self.open = torch.deg2rad(torch.tensor(open_deg, **opts))
        self.span = torch.deg2rad(torch.tensor(closed_deg, **opts)) - self.open
        self.graspable = torch.tensor([n in objects for n in names], dtype=torch.bool, device=opts["device"])
        self.on_reset()

    def on_reset(self) -> None:
        count = len(self.plant.objects.specs)
        shape, device = (self.batch_size, count), self.plant.angles.device
        self.held = torch.zeros(shape, dtype=torch.bool, device=device)
        self.resting = torch.zeros(shape, dtype=torch.bool, device=device)
        self.closure = self.grip_closure(self.plant.angles)

    def grip_closure(self, angles: torch.Tensor) -> torch.Tensor:
        """``c`` ``(B,)`` of joint angles ``(B, J)`` (radians)."""
        return ((angles[:, self.grip_joints] - self.open) / self.span).clamp(0.0, 1.0).mean(-1)

    def step(self, action: torch.Tensor | None = None) -> tuple[Observation, Observation]:
        _, info = self.plant.step(action)
        self._grasp(info["ends"][:, self.hand_link])
        # observed again after the grasp moved the held objects: the noise of the plant's own observation is drawn and discarded
        return self.observe()

    def _grasp(self, hand: torch.Tensor) -> None:
        """Update what is held from the new closure and the hand point ``(B, 2)``; move the held objects to the hand."""
        objects = self.plant.objects
        closure = self.grip_closure(self.plant.angles)
        closed, closing = closure >= self.closed_at, (self.closure < self.closed_at) & (closure >= self.closed_at)
        distance = (objects.position - hand.unsqueeze(1)).norm(dim=-1)  # (B, N)
        within = self.graspable & (distance <= self.radius) & ~self.held
        nearest = torch.where(within, distance, torch.inf).argmin(-1, keepdim=True)  # one object at a time
        free_hand = ~self.held.any(-1, keepdim=True)
        first = torch.arange(within.shape[1], device=within.device) == nearest
        grasped = within & first & (closing & free_hand.squeeze(-1)).unsqueeze(-1)
        carried = self.held | grasped  # at the hand at the end of the step, also when the grip opens in it
        released = self.held & ~closed.unsqueeze(-1)
        self.held = carried & ~released
        self.resting = (self.resting | released) & ~grasped
        still = (carried | self.resting).unsqueeze(-1)
        objects.vel = torch.where(still, torch.zeros_like(objects.vel), objects.vel)
        objects.position = torch.where(carried.unsqueeze(-1), hand.unsqueeze(1).to(objects.position), objects.position)
        self.closure = closure

    def added(self, info: Observation) -> Observation:
        extra = {"grip": self.closure.unsqueeze(-1), "grasp": info["ends"][:, self.hand_link]}
        for i, spec in enumerate(self.plant.objects.specs):
            extra[f"held_{spec.name}"] = self.held[:, i : i + 1].to(self.closure.dtype)
            extra[f"resting_{spec.name}"] = self.resting[:, i : i + 1].to(self.closure.dtype)
        return extra

    def extra_state(self) -> dict:
        return {"held": self.held.clone(), "resting": self.resting.clone(), "closure": self.closure.clone()}

    def load_extra_state(self, state: dict) -> None:
        self.held, self.resting, self.closure = state["held"].clone(), state["resting"].clone(), state["closure"].clone()
