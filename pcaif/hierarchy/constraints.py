r"""Priors and constraints on a body's states: where its beliefs are held, and where they must not go.

* :class:`OrientationHold`: chosen links held at absolute orientations, a linear intention on the joint
  angles (``eq:intention``, ``fig:example_maintain``), used as the mean of the intrinsic unit's prior;
* :class:`JointLimits`: the joint angles kept inside their limits, the prior mean ``clamp(θ, lo, hi)``;
* :class:`ObstacleDepth`: how deep each link lies inside discs around obstacle causes, the error
  ``ε_c = c(beliefs)`` of a :class:`~pcaif.Constraint` that keeps the body out of them
  (``fig:example_reachavoid``);
* :func:`link_obstacle_distances`: the distance of every link's segment from every obstacle, which
  :class:`ObstacleDepth` and the posture planner's clearance (:class:`~pcaif.hierarchy.PosturePlanner`) share.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from ..kinematics.planar import closest_points_on_segments
from .ie import PlanarIE

__all__ = ["OrientationHold", "JointLimits", "ObstacleDepth", "link_obstacle_distances"]


def link_obstacle_distances(ie: PlanarIE, frames: torch.Tensor, obstacles: torch.Tensor) -> torch.Tensor:
    """``(…, L, O)``: distance from each link of ``frames (…, L, 4)``, the segment from its parent's position
    (or the base) to its own, to each obstacle ``(…, 1, O, 2)`` (broadcast against the links)."""
    starts, ends = ie.parent_frames(frames)[..., :2], frames[..., :2]
    _, closest = closest_points_on_segments(starts.unsqueeze(-2), ends.unsqueeze(-2), obstacles)  # (…, L, O, 2)
    return (closest - obstacles).square().sum(-1).clamp_min(1e-12).sqrt()  # a norm with a gradient at 0


class OrientationHold(nn.Module):
    r"""A prior that holds chosen links at absolute orientations, on the angles' path (``fig:example_maintain``).

    In a planar tree a link's absolute orientation is the base orientation plus its own and its ancestors'
    joint angles, ``φ_j = φ_0 + Σ_k A_jk θ_k``: linear in the intrinsic beliefs. Used as the ``mean`` of
    the intrinsic unit's :class:`~pcaif.Prior`, it predicts every angle as its own belief except the held
    joint's, ``η_j = θ_j + wrap(φ*_j − φ_j)``, and, at the first order, ``η_j' = θ_j' − φ_j'``. The prior
    errors are then ``φ_j − φ*_j`` and ``φ_j'``: the whole chain is held to the orientation and to zero
    angular velocity of the link at once (a linear intention ``W θ + b``, ``eq:intention``), so the held
    joint turns against the motion of the joints above it without a lag, and the reach moves the others
    so as not to disturb it. The errors of the other joints are zero whatever their precision.

    Args:
        ancestors: ``(L, L)`` ancestor-or-self matrix of the body (:attr:`BodySpec.ancestors`).
        links: the held links; orientations: their target orientations (radians).
        unit: the intrinsic unit's name; base: orientation of the base frame (radians).
        orders: 1 holds the orientation, 2 also its velocity at zero.
        entity: the entity whose links are held.
    """

    def __init__(
        self,
        ancestors: torch.Tensor,
        links: Sequence[int],
        orientations: Sequence[float],
        unit: str = "intrinsic",
        base: float = 0.0,
        orders: int = 2,
        entity: int = 0,
    ):
        super().__init__()
        if len(links) != len(orientations):
            raise ValueError(f"orientation hold: {len(links)} links but {len(orientations)} orientations")
        if orders not in (1, 2):
            raise ValueError(f"orientation hold: orders must be 1 or 2, got {orders}")
        self.register_buffer("rows", ancestors[list(links)].to(torch.get_default_dtype()))  # (H, L)
        self.register_buffer("links", torch.tensor(list(links)))
        self.register_buffer("targets", torch.as_tensor(orientations, dtype=torch.get_default_dtype()))
        self.unit, self.base, self.orders, self.entity = unit, base, orders, entity

    def forward(self, beliefs) -> torch.Tensor:
        mu = beliefs[self.unit][0][:, : self.orders]  # (B, K', E, L)
        phi = mu[:, :, self.entity] @ self.rows.T  # (B, K', H)
        err = self.targets - self.base - phi[:, 0]
        shift = torch.cat([torch.atan2(torch.sin(err), torch.cos(err)).unsqueeze(1), -phi[:, 1:]], dim=1)
        ent = mu[:, :, self.entity].index_add(2, self.links, shift)
        return torch.cat([mu[:, :, : self.entity], ent.unsqueeze(2), mu[:, :, self.entity + 1 :]], dim=2)


class JointLimits(nn.Module):
    r"""A prior that keeps the believed joint angles inside their limits: ``η = clamp(θ, lo, hi)``.

    Used as the ``mean`` of the intrinsic unit's :class:`~pcaif.Prior`, its error ``θ − clamp(θ, lo, hi)``
    is zero inside the limits and grows linearly outside, so the energy is a one-sided quadratic wall.
    Without it the belief can ask for an angle the plant's joint stops at, and the hand then stays off
    the belief for as long as the target asks for it.

    Args:
        lower, upper: ``(L,)`` limits (radians) of every link of ``entity``.
        unit: the intrinsic unit's name.
    """

    def __init__(self, lower: Sequence[float], upper: Sequence[float], unit: str = "intrinsic", entity: int = 0):
        super().__init__()
        lower, upper = (
            torch.as_tensor(lower, dtype=torch.get_default_dtype()),
            torch.as_tensor(upper, dtype=torch.get_default_dtype()),
        )
        if lower.shape != upper.shape or lower.dim() != 1 or not bool((lower < upper).all()):
            raise ValueError(f"joint limits: need two (L,) vectors with lower < upper, got {lower.tolist()} and {upper.tolist()}")
        self.register_buffer("lower", lower)
        self.register_buffer("upper", upper)
        self.unit, self.entity = unit, entity

    def forward(self, beliefs) -> torch.Tensor:
        mu = beliefs[self.unit][0][:, 0]  # (B, E, L)
        limited = torch.clamp(mu[:, self.entity], self.lower, self.upper)
        return torch.cat([mu[:, : self.entity], limited.unsqueeze(1), mu[:, self.entity + 1 :]], dim=1)


class ObstacleDepth(nn.Module):
    r"""How deep each link lies inside a disc around obstacle causes: the error of a :class:`~pcaif.Constraint`.

    For link ``j``, the segment from its parent's position (or the base) to its own, and an obstacle
    ``o`` (a hidden cause, taken as given), the depth is ``max(0, r − |c − o|)`` with ``c`` the segment's
    point closest to ``o``. Its gradient pushes the segment's two ends away from the obstacle as a rigid
    link shares a force at ``c`` (``t`` of it at the end, ``1 − t`` at the start).

    The body is measured where the beliefs put it, in one or both of two ways (``sources``):

    * ``"frames"``: the extrinsic beliefs ``μ_e``;
    * ``"angles"``: the forward kinematics of the intrinsic beliefs, ``T`` applied along the chain from
      the base (``PlanarIE.chain_from_angles``). The arm follows the angles, and the frames can stray
      from them by as much as the IE link is elastic, so this is the body that must stay out.

    Args:
        obstacles: indices of the obstacle causes in ``ṽ (B, Kv, C, 2)``.
        radii: ``r`` of each obstacle (model units): its size plus a margin.
        ie: the body's transformations.
        sources: ``("frames", "angles")`` or either one.
        extrinsic, intrinsic: unit names; entity: whose links.
    """

    SOURCES = ("frames", "angles")

    def __init__(
        self,
        obstacles: Sequence[int],
        radii: Sequence[float],
        ie: PlanarIE,
        sources: Sequence[str] = SOURCES,
        extrinsic: str = "extrinsic",
        intrinsic: str = "intrinsic",
        entity: int = 0,
    ):
        super().__init__()
        obstacles, radii = list(obstacles), torch.as_tensor(radii, dtype=torch.get_default_dtype()).reshape(-1)
        if len(radii) != len(obstacles) or not bool((radii > 0).all()):
            raise ValueError(f"obstacle depth: need one radius > 0 per obstacle ({len(obstacles)}), got {radii.tolist()}")
        unknown = set(sources) - set(self.SOURCES)
        if unknown or not sources:
            raise ValueError(f"obstacle depth: sources must be some of {self.SOURCES}, got {list(sources)}")
        self.register_buffer("obstacles", torch.tensor(obstacles))
        self.register_buffer("radii", radii)
        self.ie, self.sources = ie, tuple(sources)
        self.extrinsic, self.intrinsic, self.entity = extrinsic, intrinsic, entity

    def depth(self, frames: torch.Tensor, obstacles: torch.Tensor) -> torch.Tensor:
        """``(B, L, O)`` depths of the links of ``frames (B, L, 4)`` (each from its parent's frame, or the
        base) for ``obstacles (B, 1, O, 2)``."""
        dist = link_obstacle_distances(self.ie, frames, obstacles)  # (B, L, O)
        return torch.relu(self.radii.to(dist) - dist)

    def forward(self, beliefs) -> torch.Tensor:
        mu_e, mu_v = beliefs[self.extrinsic]
        obstacles = mu_v[:, 0].index_select(1, self.obstacles).detach().unsqueeze(1)  # (B, 1, O, 2)
        out = []
        if "frames" in self.sources:
            out.append(self.depth(mu_e[:, 0, self.entity], obstacles))
        if "angles" in self.sources:
            angles = beliefs[self.intrinsic][0][:, 0, self.entity]  # (B, L)
            out.append(self.depth(self.ie.chain_from_angles(angles), obstacles))
        return torch.stack(out, dim=1)  # (B, len(sources), L, O)
