"""Pieces of a joint-angle arm's model: the hand position of every entity's configuration, positions seen within
the arm's reach, and touch as a latch."""

from __future__ import annotations

import torch
from torch import nn

from ..core import Sensor
from ..kinematics import planar_forward_kinematics

__all__ = ["HandPositions", "ReachSensor", "Latch"]


class HandPositions(nn.Module):
    """``g_v``: the hand position of every entity's configuration, divided by ``scale``: ``(B, N, 2)``."""

    def __init__(self, lengths: torch.Tensor, scale: float):
        super().__init__()
        self.register_buffer("lengths", torch.as_tensor(lengths))
        self.scale = scale

    def forward(self, x: torch.Tensor, v=None) -> torch.Tensor:
        return planar_forward_kinematics(x, self.lengths)[..., -1, :] / self.scale


class ReachSensor(Sensor):
    r"""A :class:`~pcaif.Sensor` of positions around the base that sees a point beyond the arm's reach ``ρ`` at the
    edge of the reach, in its direction: ``o · min(1, ρ / |o|)`` (after ``scale``).

    An entity's configuration ``θ`` can only put its hand ``g(θ)`` inside the reach. For a point ``d`` beyond it the
    error of ``½ π |o − g(θ)|²`` cannot vanish, and the energy's curvature at the stretched posture, ``π (JᵀJ + d R)``
    (``R`` the distances from the joints to the hand), grows with ``d`` until the explicit Euler step diverges; seen at
    the edge, a point out of reach is the stretched posture toward it, as stiff as any other.

    With ``orders = 2`` (one source) the velocity is embedded from the seen, clipped positions: the point's own
    velocity within the reach, the motion of its shadow on the edge beyond it.

    Args:
        reach: ``ρ``, in the sensor's units (``1`` for positions divided by the arm's length).
        others: as :class:`~pcaif.Sensor`, with positions ``(…, 2)`` (several sources only stacked as entities).
    """

    def __init__(self, *args, reach: float, **kwargs):
        super().__init__(*args, **kwargs)
        if not reach > 0 or (len(self.sources) > 1 and not self.stack):
            raise ValueError(f"reach sensor '{self.unit}/{self.modality}': needs reach > 0 and positions, not orders, as sources")
        self.reach = reach

    def read(self, obs):
        clipped = {key: self._clip(obs[key]) for key in self.sources if key in obs}  # a missing key: named by the Sensor
        return super().read({**obs, **clipped})

    def _clip(self, point: torch.Tensor) -> torch.Tensor:
        """``point`` moved onto the edge of the reach (after ``scale``) where it lies beyond it."""
        norm = (self.scale * point).norm(dim=-1, keepdim=True)
        return torch.where(norm > self.reach, point * (self.reach / norm.clamp_min(1e-12)), point)


class Latch(nn.Module):
    """``f(x) = κ (σ(γ (x − θ)) − x)``: a one-bit memory with stable states near 0 and 1, switched at ``θ``."""

    def __init__(self, strength: float, threshold: float, steepness: float):
        super().__init__()
        self.strength, self.threshold, self.steepness = strength, threshold, steepness

    def forward(self, x: torch.Tensor, v=None) -> torch.Tensor:
        return self.strength * (torch.sigmoid(self.steepness * (x - self.threshold)) - x)
