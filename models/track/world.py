"""The generative process of ``track``: a 1-DoF arm and a target rotating around its base."""

from __future__ import annotations

from pcaif import ArmWorld, ObjectSpec
from pcaif.bodies import proprio_noise

from .config import LENGTH, TrackConfig


def track_world(cfg: TrackConfig) -> ArmWorld:
    """The arm (from ``belief_init_deg``) and the target, from ``target_start_deg`` at ``target_speed_deg`` a step."""
    target = ObjectSpec(
        "target",
        motion="rotating",
        radius=LENGTH,
        phase_deg=cfg.target_start_deg,
        angular_speed_deg=cfg.target_speed_deg,
        size=6.0,
    )
    return ArmWorld(
        [LENGTH],
        [cfg.belief_init_deg],
        dt=cfg.dt,
        objects=[target],
        noise=proprio_noise(cfg.proprio),
        batch_size=cfg.batch_size,
        device=cfg.device,
    )
