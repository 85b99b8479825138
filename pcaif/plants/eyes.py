"""Binocular eyes: a plant of gaze angles that see one static target each through a pinhole projection."""

from __future__ import annotations

import math

import torch

from ..core.errors import check_tensor
from .base import Observation, add_noise

__all__ = ["BinocularEyes"]


class BinocularEyes:
    """Generative process: ``θ_{t+1} = clip(θ_t + Δt a_t, ±limit)`` for every eye, one static target per batch element.

    Observations: ``joint_angles`` and ``joint_velocities`` ``(B, N)`` (the gaze angles, radians, and
    their velocities), ``image`` ``(B, N)`` (the target's projection in every eye). ``info`` holds the
    same without noise, plus ``target`` ``(B, 2)``. An eye turned so far that the target is behind it
    raises ``ValueError`` (its image is undefined).

    Args:
        projection: the eyes (positions, focal length).
        targets: ``(B, 2)`` head-frame targets.
        init_angles_deg: ``(N,)`` initial gaze angles; limit_deg: the eyes turn within ``±limit_deg``.
        dt: time between steps. noise: ``{observation key: std}``.
    """

    def __init__(self, projection, targets, init_angles_deg, *, limit_deg: float, dt: float, noise=None, device=None):
        self.projection = projection.to(device)
        self.targets = torch.as_tensor(targets, dtype=torch.get_default_dtype(), device=device)
        self.batch_size = self.targets.shape[0]
        check_tensor("eyes: targets", self.targets, (self.batch_size, 2))
        self.init = torch.deg2rad(torch.as_tensor(init_angles_deg, dtype=self.targets.dtype, device=device))
        self.limit, self.dt = math.radians(limit_deg), dt
        self.noise = dict(noise or {})
        self.generator = torch.Generator(device=self.targets.device)
        self.reset(0)

    def reset(self, seed: int | None = None) -> Observation:
        if seed is not None:
            self.generator.manual_seed(seed)
        self.angles = self.init.expand(self.batch_size, self.projection.num_eyes).clone()
        self.velocities = torch.zeros_like(self.angles)
        return self.observe()[0]

    def step(self, action: torch.Tensor | None) -> tuple[Observation, Observation]:
        if action is None:
            action = torch.zeros_like(self.angles)
        check_tensor("eyes action", action, tuple(self.angles.shape))
        new = (self.angles + self.dt * action.to(self.angles)).clamp(-self.limit, self.limit)
        self.velocities = (new - self.angles) / self.dt
        self.angles = new
        return self.observe()

    def observe(self) -> tuple[Observation, Observation]:
        try:
            image = self.projection(self.angles, self.targets)  # (B, N)
        except ValueError as err:
            raise ValueError(f"eyes: the target left the field of view ({err}); the eye loop is unstable") from None
        info: Observation = {
            "joint_angles": self.angles,
            "joint_velocities": self.velocities,
            "image": image,
            "target": self.targets,
        }
        obs = add_noise(info, self.noise, self.generator, "eyes")
        self.last_observation = obs
        return obs, info

    def state_dict(self) -> dict:
        state = {"angles": self.angles.clone(), "velocities": self.velocities.clone(), "generator": self.generator.get_state()}
        state["last_observation"] = {k: v.clone() for k, v in self.last_observation.items()}
        return state

    def load_state_dict(self, state: dict) -> None:
        self.angles, self.velocities = state["angles"].clone(), state["velocities"].clone()
        self.generator.set_state(state["generator"])
        self.last_observation = {k: v.clone() for k, v in state["last_observation"].items()}
