"""The continuous level of ``dynamic_inference``: the 1-DoF arm unit over the self and the two objects, and its
hybrid unit, which compares the reduced models "follow the ball" and "follow the square"."""

from __future__ import annotations

import math

import torch

from pcaif import Likelihood, Precision, Sensor, Unit
from pcaif.bodies import proprio_pathway
from pcaif.bodies.arm import HandPositions
from pcaif.core import follow_intentions
from pcaif.hybrid import HybridUnit

from .config import OBJECTS, DynamicInferenceConfig


def hybrid_arm(cfg: DynamicInferenceConfig) -> tuple[Unit, HybridUnit, Sensor]:
    """The arm unit (self, ball, square) with ``fₘ = k (x_m − x_self)``, its hybrid unit, and its proprioceptive sensor."""
    entities = 1 + len(OBJECTS)
    proprio, proprio_sensor, _ = proprio_pathway(cfg.proprio, cfg.dt, "arm", 1)
    vision = Likelihood(HandPositions(torch.tensor([cfg.length]), cfg.length), Precision(cfg.pi_visual, name="arm/vision"))
    arm = Unit(
        "arm",
        (entities, 1),
        orders=2,
        init_state=math.radians(cfg.arm_init_deg),
        dynamics=follow_intentions(entities, cfg.intention_gain),
        dynamics_precision=Precision(cfg.pi_dynamics, name="arm/dynamics"),
        likelihoods={"proprio": proprio, "vision": vision},
        cause_shape=(len(OBJECTS),),
        batch_size=cfg.batch_size,
    )
    # Laplace precision of x': the dynamics error, plus the observed velocity of the self
    posterior = torch.full((entities, 1), cfg.pi_dynamics)
    posterior[0] += cfg.proprio.pi_vel
    hybrid = HybridUnit(arm, "target", posterior_precision=posterior)
    return arm, hybrid, proprio_sensor
