"""The generative process of ``affordances``: the arm with a ball and a square moving in straight lines inside walls."""

from __future__ import annotations

from pcaif import ArmWorld, ObjectSpec
from pcaif.bodies import plant_noise

from .._common import walls
from .config import AffordancesConfig
from .model import OBJECTS


def scene_plant(cfg: AffordancesConfig) -> ArmWorld:
    """The arm with the ball and the square moving in straight lines, bouncing off the workspace's walls."""
    size = cfg.touch_radius / 2
    box = walls(cfg.workspace, size)
    objects = [
        ObjectSpec("ball", "ball", "linear", cfg.ball_start, cfg.ball_velocity, cfg.start_jitter, box, size=size),
        ObjectSpec("square", "square", "linear", cfg.square_start, cfg.square_velocity, cfg.start_jitter, box, size=size),
    ]
    noise = plant_noise(cfg.proprio, cfg.noise_visual, ("hand", *OBJECTS))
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
