"""Reacher-v5 as the IE arm sees it: unwrapped joint angles, link ends and the target, in the agent's time units."""

from __future__ import annotations

import torch

from pcaif.bodies.mujoco import MujocoBody
from pcaif.core.angles import unwrap_angles
from pcaif.plants import GymPlant, PlantWrapper

PHYSICAL_STEP = 0.02  #: Reacher-v5's control step (s): frame_skip 2 of MuJoCo's 0.01 s


class ReacherWorld(PlantWrapper):
    """A :class:`~pcaif.plants.GymPlant` of Reacher-v5 whose observations are those of an :class:`~pcaif.ArmWorld`.

    ``joint_angles`` are unwrapped from the observed ``cos``/``sin`` (continuous across ±π), ``ends`` and
    ``hand`` are the forward kinematics of the MuJoCo body at those angles (what a camera on the arm would
    see), ``target`` is the target's position, and velocities are per agent time unit: one plant step is
    ``dt`` of the agent's time, so they are the env's rad/s times ``time_scale = PHYSICAL_STEP / dt``.

    Args:
        plant: the env (with :func:`~pcaif.plants.reacher_observation`); body: its arm (:func:`~pcaif.bodies.body_from_mujoco`).
        dt: the agent's time per plant step.
    """

    def __init__(self, plant: GymPlant, body: MujocoBody, dt: float):
        super().__init__(plant)
        self.body, self.time_scale, self.previous = body, PHYSICAL_STEP / dt, None

    def _convert(self, obs: dict) -> dict:
        angles = unwrap_angles(obs["joint_cos"], obs["joint_sin"], self.previous)
        self.previous = angles
        ends = self.body.ends(angles.double()).to(angles)  # (B, L, 2)
        return {
            "joint_angles": angles,
            "joint_velocities": obs["joint_velocities"] * self.time_scale,
            "ends": ends,
            "hand": ends[:, -1],
            "target": obs["target"],
        }

    def reset(self, seed: int | None = None):
        self.previous = None
        self.last_observation = self._convert(self.plant.reset(seed))
        return self.last_observation

    def step(self, action: torch.Tensor | None = None):
        obs, info = self.plant.step(action)
        self.last_observation = self._convert(obs)
        return self.last_observation, {**info, **self.last_observation}
