"""The agent of ``affordances``: the factorised arm unit over the self and the two objects."""

from __future__ import annotations

import torch

from pcaif import Likelihood, Precision, Prior, Unit
from pcaif.bodies import proprio_pathway
from pcaif.bodies.arm import HandPositions
from pcaif.core import copy_intentions

from .config import AffordancesConfig

OBJECTS = ("ball", "square")  #: entity 1 and 2 of the factorised hidden states


def arm_unit(cfg: AffordancesConfig, scale: float):
    """The factorised arm unit (self, ball, square) with its proprioceptive pathway."""
    joints, entities = len(cfg.lengths), 1 + len(OBJECTS)
    proprio, proprio_sensor, action_map = proprio_pathway(cfg.proprio, cfg.dt, "arm", joints)
    # one visual modality with an entity axis: the hand (entity 0) and the objects
    vision = Likelihood(HandPositions(torch.tensor(cfg.lengths), scale), Precision(cfg.pi_visual, name="arm/vision"))
    arm = Unit(
        "arm",
        (entities, joints),
        orders=2,
        init_state=torch.deg2rad(torch.tensor(cfg.arm_init_deg)).expand(entities, joints),
        dynamics=copy_intentions(entities, joints, [1 + i for i in range(len(OBJECTS))]),
        dynamics_precision=Precision(cfg.pi_dynamics, name="arm/dynamics"),
        likelihoods={"proprio": proprio, "vision": vision},
        cause_shape=(len(OBJECTS),),
        init_cause=torch.tensor([1.0, 0.0]),
        prior_v=Prior(Precision(cfg.touch.pi_cause_prior, name="arm/prior_v"), mean=cfg.touch.cause_prior()),
        cause_rate=cfg.cause_rate,
        batch_size=cfg.batch_size,
    )
    return arm, proprio_sensor, action_map
