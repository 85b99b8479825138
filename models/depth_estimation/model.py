"""The generative model of ``depth_estimation``: the ``eyes`` unit, its sensors and reflex arc, and its belief of the target."""

from __future__ import annotations

import torch

from pcaif import Agent, Likelihood, Precision, Sensor, SensorMap, Unit
from pcaif.bodies import proprio_pathway
from pcaif.bodies.eyes import Fixation, TargetImages, cause_of, head_point
from pcaif.hierarchy import PerspectiveProjection

from .config import DepthEstimationConfig


def build_agent(cfg: DepthEstimationConfig) -> Agent:
    """The ``eyes`` unit (gaze angles; the target as the hidden cause), its sensors and reflex arc."""
    scale, coords = cfg.length_unit, cfg.target_coordinates
    model = PerspectiveProjection([e / scale for e in cfg.eye_positions()], 1.0, min_depth=cfg.min_depth / scale)
    proprio, proprio_sensor, action_map = proprio_pathway(cfg.proprio, cfg.dt, "eyes", model.num_eyes)
    image = Likelihood(TargetImages(model, coords), Precision(cfg.pi_image, name="eyes/image"))
    unit = Unit(
        "eyes",
        (model.num_eyes,),
        orders=2,
        init_state=torch.deg2rad(torch.tensor(cfg.init_deg)),
        dynamics=Fixation(model, cfg.fixation_gain, coords),
        dynamics_precision=Precision(cfg.pi_dynamics, name="eyes/dynamics"),
        likelihoods={"proprio": proprio, "image": image},
        cause_shape=(2,),
        cause_rate=cfg.cause_rate,
        init_cause=cause_of(torch.tensor(cfg.belief_init) / scale, coords),
        batch_size=cfg.batch_size,
    )
    sensors = SensorMap([proprio_sensor, Sensor("image", "eyes", "image", scale=1 / cfg.focal_length)])
    return Agent([unit], dt=cfg.dt, sensors=sensors, action_map=action_map, dt_action=cfg.proprio.dt_action)


def believed_target(cfg: DepthEstimationConfig, mu_v: torch.Tensor) -> torch.Tensor:
    """The believed target in plant units ``(…, 2)`` from cause beliefs ``(…, 1, 2)``."""
    return head_point(mu_v[..., 0, :], cfg.target_coordinates) * cfg.length_unit
