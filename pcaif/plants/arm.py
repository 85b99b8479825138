"""A planar N-DoF arm with velocity-controlled joints, in a scene of moving objects."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

from ..core.errors import check_tensor
from ..kinematics.tree import BodySpec, LinkSpec, tree_forward_kinematics
from .base import Observation, add_noise
from .objects import MovingObjects, ObjectSpec

__all__ = ["ArmWorld"]


class ArmWorld:
    """Generative process: ``θ_{t+1} = clip(θ_t + Δt a_t, limits)``, objects moving, touch sensed.

    Observations (each ``(B, …)``): ``joint_angles`` and ``joint_velocities`` ``(B, J)`` (radians,
    radians per time unit), ``ends`` ``(B, J, 2)`` (end of every link), ``hand`` ``(B, 2)`` (end of the
    last link), ``joints`` ``(B, J + 1, 2)`` (base, then ``ends``; a polyline for chains), one
    ``(B, 2)`` position per object, ``<name>_angle``
    ``(B, 1)`` (unwrapped phase of a rotating object) and ``touch_<name>`` ``(B, 1)`` (1 when the hand is
    within ``touch_radius`` of the object). Gaussian noise of the given std is added to the keys in
    ``noise``. ``info`` holds the same keys without noise plus ``joints`` ``(B, J + 1, 2)``.

    Args:
        lengths: ``(J,)`` link lengths.
        init_angles_deg: initial joint angles (degrees).
        limits_deg: ``(J, 2)`` joint limits in degrees, or ``None`` for none.
        dt: time between steps (velocities are per time unit).
        objects: the scene.
        touch_radius: distance at which the hand touches an object.
        noise: ``{observation key: std}``.
        batch_size: number of independent copies ``B``.
        parents: parent link of each link (``-1`` = base) for a tree; default a serial chain.

    """

    def __init__(
        self,
        lengths: Sequence[float],
        init_angles_deg: Sequence[float],
        *,
        limits_deg: Sequence[Sequence[float]] | None = None,
        dt: float = 1.0,
        objects: Sequence[ObjectSpec] = (),
        touch_radius: float = 40.0,
        noise: dict[str, float] | None = None,
        batch_size: int = 1,
        device: torch.device | str | None = None,
        parents: Sequence[int] | None = None,
    ):
        self.lengths = torch.as_tensor(lengths, dtype=torch.get_default_dtype(), device=device)
        joints = self.lengths.shape[0]
        self.parents = list(range(-1, joints - 1)) if parents is None else list(parents)
        self.ancestors = BodySpec([LinkSpec(f"link{j}", p, 1.0) for j, p in enumerate(self.parents)]).ancestors.to(self.lengths)
        if self.lengths.dim() != 1 or (self.lengths <= 0).any():
            raise ValueError(f"arm: lengths must be a list of positive numbers, got {list(lengths)}")
        if len(init_angles_deg) != joints:
            raise ValueError(f"arm: init_angles_deg has {len(init_angles_deg)} entries for {joints} joints")
        self.init = torch.deg2rad(torch.as_tensor(init_angles_deg, dtype=self.lengths.dtype, device=device))
        lim = [[-math.inf, math.inf]] * joints if limits_deg is None else limits_deg
        lim = torch.deg2rad(torch.as_tensor(lim, dtype=self.lengths.dtype, device=device))
        if lim.shape != (joints, 2) or (lim[:, 0] >= lim[:, 1]).any():
            raise ValueError(f"arm: limits_deg must be (J={joints}, 2) with min < max, got {limits_deg}")
        self.lo, self.hi = lim[:, 0], lim[:, 1]
        self.dt = dt
        self.objects = MovingObjects(list(objects), batch_size, self.lengths.dtype, device)
        self.touch_radius = touch_radius
        self.noise = dict(noise or {})
        self.batch_size = batch_size
        self.generator = torch.Generator(device=self.lengths.device)
        self.reset(0)

    @property
    def joints(self) -> int:
        return self.lengths.shape[0]

    def reset(self, seed: int | None = None) -> Observation:
        if seed is not None:
            self.generator.manual_seed(seed)
        self.angles = self.init.expand(self.batch_size, self.joints).clone()
        self.velocities = torch.zeros_like(self.angles)
        self.objects.reset(self.generator)
        return self.observe()[0]

    _COMMAND = "arm action"  #: how errors name the command

    def step(self, action: torch.Tensor | None) -> tuple[Observation, Observation]:
        if action is None:
            action = torch.zeros_like(self.angles)
        check_tensor(self._COMMAND, action, (self.batch_size, self.joints))
        self._move(action.to(self.angles))
        self.objects.step()
        return self.observe()

    def _move(self, action: torch.Tensor) -> None:
        """Advance the joints by one step of the command ``(B, J)``: here a velocity, ``θ ← clip(θ + Δt a)``."""
        new = torch.clamp(self.angles + self.dt * action, self.lo, self.hi)
        self.velocities = (new - self.angles) / self.dt
        self.angles = new

    @classmethod
    def from_body(cls, body: BodySpec, **kwargs) -> ArmWorld:
        """A plant for a validated :class:`~pcaif.kinematics.BodySpec` (chain or tree)."""
        return cls(body.lengths, body.init_deg, limits_deg=body.limits_deg, parents=body.parents, **kwargs)

    def observe(self) -> tuple[Observation, Observation]:
        """Observations and ground truth of the current state (noise is drawn from the generator)."""
        _, ends = tree_forward_kinematics(self.angles, self.lengths, self.ancestors)  # (B, L, 2)
        hand = ends[:, -1]
        joints = torch.cat([torch.zeros_like(ends[:, :1]), ends], dim=1)
        info: Observation = {
            "joint_angles": self.angles,
            "joint_velocities": self.velocities,
            "hand": hand,
            "ends": ends,
            "joints": joints,
        }

        for i, spec in enumerate(self.objects.specs):
            pos = self.objects.position[:, i]
            info[spec.name] = pos
            info[f"{spec.name}_angle"] = self.objects.phase[:, i : i + 1]
            info[f"touch_{spec.name}"] = ((hand - pos).norm(dim=-1, keepdim=True) < self.touch_radius).to(hand.dtype)
        obs = add_noise(info, self.noise, self.generator, "arm")
        self.last_observation = obs
        return obs, info

    _STATE = ("angles", "velocities")
    _OBJECT_STATE = ("position", "vel", "phase")

    def state_dict(self) -> dict:
        """Everything that evolves, the generator's state included."""
        state = {k: getattr(self, k).clone() for k in self._STATE}
        state.update({f"objects.{k}": getattr(self.objects, k).clone() for k in self._OBJECT_STATE})
        state["generator"] = self.generator.get_state()
        state["last_observation"] = {k: v.clone() for k, v in self.last_observation.items()}
        return state

    def load_state_dict(self, state: dict) -> None:
        for k in self._STATE:
            setattr(self, k, state[k].clone())
        for k in self._OBJECT_STATE:
            setattr(self.objects, k, state[f"objects.{k}"].clone())
        self.generator.set_state(state["generator"])
        self.last_observation = {k: v.clone() for k, v in state["last_observation"].items()}
