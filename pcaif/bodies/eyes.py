"""The eyes' model of a target (``fig:example_camera``): its images in every eye and the fixation attractor.

The target is a hidden cause in the head frame, held as ``(x, depth)`` or ``(x, 1/depth)``
(:data:`COORDINATES`): along the depth the images' curvature falls as ``1/D⁴`` in ``(x, D)`` but not in
inverse depth.
"""

from __future__ import annotations

import torch
from torch import nn

from ..hierarchy import PerspectiveProjection

__all__ = ["COORDINATES", "MIN_INVERSE_DEPTH", "Fixation", "TargetImages", "cause_of", "head_point"]

COORDINATES = ("depth", "inverse_depth")
MIN_INVERSE_DEPTH = 1e-3  #: ``1/depth`` is clamped here (model units): the model's farthest point


def head_point(v: torch.Tensor, coordinates: str) -> torch.Tensor:
    """The believed target in the head frame ``(…, 2)`` from the cause: ``(x, depth)`` as it is, or ``(x, 1/depth)``."""
    if coordinates == "depth":
        return v
    return torch.stack([v[..., 0], 1 / v[..., 1].clamp_min(MIN_INVERSE_DEPTH)], dim=-1)


def cause_of(point: torch.Tensor, coordinates: str) -> torch.Tensor:
    """The inverse of :func:`head_point`."""
    return point if coordinates == "depth" else torch.stack([point[..., 0], 1 / point[..., 1]], dim=-1)


class TargetImages(nn.Module):
    """``g_image(θ, ṽ)``: the believed target ``v (B, 1, 2)`` projected into every eye at the angles ``θ (B, N)``."""

    def __init__(self, projection: PerspectiveProjection, coordinates: str = "depth"):
        super().__init__()
        self.projection, self.coordinates = projection, coordinates

    def forward(self, x: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        return self.projection(x, head_point(v[:, 0], self.coordinates))


class Fixation(nn.Module):
    """``f(θ, ṽ) = k (θ*(v) − θ)``: every eye turns toward the believed target, ``θ*_i = atan2(v − e_i)``."""

    def __init__(self, projection: PerspectiveProjection, gain: float, coordinates: str = "depth"):
        super().__init__()
        self.projection, self.gain, self.coordinates = projection, gain, coordinates

    def forward(self, x: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        return self.gain * (self.projection.fixation_angles(head_point(v[:, 0], self.coordinates)) - x)
