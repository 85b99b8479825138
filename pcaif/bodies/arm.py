"""Pieces of a joint-angle arm's model: the hand position of every entity's configuration, and touch as a latch."""

from __future__ import annotations

import torch
from torch import nn

from ..kinematics import planar_forward_kinematics

__all__ = ["HandPositions", "Latch"]


class HandPositions(nn.Module):
    """``g_v``: the hand position of every entity's configuration, divided by ``scale``: ``(B, N, 2)``."""

    def __init__(self, lengths: torch.Tensor, scale: float):
        super().__init__()
        self.register_buffer("lengths", torch.as_tensor(lengths))
        self.scale = scale

    def forward(self, x: torch.Tensor, v=None) -> torch.Tensor:
        return planar_forward_kinematics(x, self.lengths)[..., -1, :] / self.scale


class Latch(nn.Module):
    """``f(x) = κ (σ(γ (x − θ)) − x)``: a one-bit memory with stable states near 0 and 1, switched at ``θ``."""

    def __init__(self, strength: float, threshold: float, steepness: float):
        super().__init__()
        self.strength, self.threshold, self.steepness = strength, threshold, steepness

    def forward(self, x: torch.Tensor, v=None) -> torch.Tensor:
        return self.strength * (torch.sigmoid(self.steepness * (x - self.threshold)) - x)
