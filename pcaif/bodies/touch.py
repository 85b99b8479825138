"""A tactile memory: a belief about having touched, with latch dynamics, that can gate a two-way cause prior.

The ``touch`` unit holds one belief ``μ_t`` observed by a touch sensor; its dynamics
``f = κ (σ(γ (μ_t − θ)) − μ_t)`` (:class:`~pcaif.bodies.arm.Latch`) make it a one-bit memory that
latches on the first touch. :meth:`TouchSettings.cause_prior` turns it into the prior of a two-way
hidden cause, ``η_v = [1 − s, s]`` with ``s = σ(β (μ_t − θ))`` (top-down only: the causes do not revise
the tactile belief). Used by ``affordances`` (``fig:example_modulation``): touch the ball, then track the
square.
"""

from __future__ import annotations

import dataclasses

import torch

from ..core import Likelihood, Precision, Unit
from ..core.settings import Settings
from .arm import Latch

__all__ = ["TouchSettings", "touch_unit"]


@dataclasses.dataclass
class TouchSettings(Settings):
    """Attributes:
    pi: precision of the touch observation; pi_dynamics: ``Πₓ`` of the latch.
    strength, threshold, steepness: ``κ``, ``θ``, ``γ`` of the latch.
    pi_cause_prior: ``Π_η,v`` of the gated cause prior; link_gain: ``β`` of its sigmoid.
    """

    pi: float = 1.0
    pi_dynamics: float = 0.25
    strength: float = 2.0
    threshold: float = 0.3
    steepness: float = 10.0
    pi_cause_prior: float = 4.0
    link_gain: float = 20.0

    def check(self) -> None:
        self.require_positive("pi", "pi_dynamics", "pi_cause_prior")

    def cause_prior(self, unit: str = "touch"):
        """``beliefs → η_v (B, 2)``: ``[1 − s, s]`` with ``s = σ(β (μ_t − θ))``, ``μ_t`` read (detached) from ``unit``."""

        def prior(beliefs):
            mu_t = beliefs[unit][0][:, 0].detach()  # (B, 1)
            s = torch.sigmoid(self.link_gain * (mu_t - self.threshold))
            return torch.cat([1 - s, s], dim=-1)

        return prior


def touch_unit(settings: TouchSettings, batch_size: int = 1, name: str = "touch") -> Unit:
    """The tactile belief: a latch observed by the ``touch`` modality."""
    return Unit(
        name,
        (1,),
        orders=2,
        dynamics=Latch(settings.strength, settings.threshold, settings.steepness),
        dynamics_precision=Precision(settings.pi_dynamics, name=f"{name}/dynamics"),
        likelihoods={"touch": Likelihood(lambda x, v: x, Precision(settings.pi, name=f"{name}/touch"), linear=True)},
        batch_size=batch_size,
    )
