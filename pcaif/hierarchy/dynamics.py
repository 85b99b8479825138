r"""Extrinsic dynamics: the functions ``f(x, ṽ)`` of an extrinsic unit's velocity prior, ``εₓ = μₓ' − f(μₓ, μ̃ᵥ)`` (``eq:eps_x``).

Each takes the frames ``x (B, E, L, 4)`` and the hidden causes ``ṽ (B, Kv, C, 2)`` and returns a velocity
for every frame, on the link positions only (:func:`position_force`); the errors of the IE link carry it to the
joint angles.

* :class:`ExtrinsicAttractor`: links toward targets held by hidden causes, ``f = k sat(v − p) + v'`` (``eq:attr``), a
  pull bounded at :data:`PULL_RADIUS`;
* :class:`LinkAttractor`: a link toward another link of the same unit (``fig:others_body``);
* :class:`Repulsion`: every link out of discs around obstacle causes;
* :class:`LineAttractor`, :class:`CircleAttractor`: a link moved along a line or a circle (``fig:example_circular``);
* :class:`SumDynamics`: several of them acting on one unit.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from ..kinematics.planar import closest_points_on_segments

__all__ = [
    "PULL_RADIUS",
    "saturate",
    "position_force",
    "ExtrinsicAttractor",
    "LinkAttractor",
    "Repulsion",
    "LineAttractor",
    "CircleAttractor",
    "SumDynamics",
]


#: ``r`` of :class:`ExtrinsicAttractor`, in model units (about one link each): a target farther than ``r`` pulls as
#: hard as one at ``r``. A smaller ``r`` slows the approach from afar (``random_reach`` at 1: 81.6 mean steps and one
#: miss in 20, against 60.6 and none for the linear pull), a larger one bends an arm stretched toward a target out of
#: reach (about 2°, 4.5° and 7° off its direction after 1500 steps at 1, 1.5 and 2).
PULL_RADIUS = 1.5


def saturate(d: torch.Tensor, radius: float) -> torch.Tensor:
    """``d / max(1, |d| / r)``: the vectors ``d (…, 2)`` themselves up to length ``r`` (bit for bit), of length ``r`` beyond."""
    return d / (d.norm(dim=-1, keepdim=True) / radius).clamp_min(1.0)


def position_force(x: torch.Tensor, entity: int, force: torch.Tensor, links: torch.Tensor | None = None) -> torch.Tensor:
    """Extrinsic dynamics that act on link positions only: zeros shaped like ``x (B, E, L, 4)``, with
    ``force (B, n, 2)`` added to the positions of ``links (n,)`` of ``entity`` (summed where a link repeats),
    or ``force (B, L, 2)`` on every link when ``links`` is ``None``. Written without in-place ops, so that
    ``torch.func.jvp`` can differentiate it."""
    force = torch.nn.functional.pad(force, (0, 2))  # (B, n, 4): no force on the orientations
    if links is None:
        links = torch.arange(x.shape[2], device=x.device)
    rows = links if entity == 0 else links + entity * x.shape[2]  # the rows of entity's links in x.flatten(1, 2)
    return torch.zeros_like(x).flatten(1, 2).index_add(1, rows, force).view_as(x)


class ExtrinsicAttractor(nn.Module):
    r"""Pull chosen links' positions toward hidden-cause targets: ``f = k sat(v − p) + v'`` (``eq:attr``).

    The cause path ``ṽ (B, Kv, C, 2)`` holds target positions; cause ``c`` attracts link ``links[c]``
    of entity ``entity``. With two cause orders the target's velocity is added (as in
    :class:`~pcaif.Attractor`), so moving targets are followed without lag.

    The pull is bounded: ``sat(d) = d / max(1, |d| / r)`` (:func:`saturate`) is the linear pull up to the
    ``radius`` ``r`` and as strong as at ``r`` beyond it. With a linear pull a far target makes the link's belief
    run away from the body at a speed that grows with the distance: the IE errors grow with it, and so does the
    curvature of the IE energy in the angles (its second-order term is ``∝ ε``), until the explicit Euler step
    diverges (the default IE arm did within 15 steps for a target ten arm lengths away). Bounded, a target out of
    reach leaves the arm stretched toward it.

    With ``max_speed`` the pull is also capped at speed ``s``: far from the target the link's belief moves at
    ``s`` (so the rest of the hierarchy keeps up with it and the IE errors stay small), near it the pull is the
    linear one, with a high gain ``k`` for a fast final approach.

    The target is taken as given by default (``detach_target``): the attractor's energy has no gradient
    on the cause, so the agent does not explain a lagging hand by believing the target closer to it (that
    bias would slow a moving target's believed velocity and stop static reaches short of the target).

    Args:
        links: link index for each attracting cause (``-1`` entries are skipped: obstacles).
        gain: ``k``; entity: which entity's links are pulled.
        max_speed: ``s`` (model units per unit time), ``None`` for no speed cap.
        detach_target: no gradient from the attractor to the target causes.
        radius: ``r`` (model units), default :data:`PULL_RADIUS`; ``None`` for the linear pull at any distance.
    """

    def __init__(
        self,
        links: Sequence[int],
        gain: float = 1.0,
        entity: int = 0,
        max_speed: float | None = None,
        detach_target: bool = True,
        radius: float | None = PULL_RADIUS,
    ):
        super().__init__()
        if max_speed is not None and max_speed <= 0:
            raise ValueError(f"extrinsic attractor: max_speed must be > 0 (or None), got {max_speed}")
        if radius is not None and not radius > 0:
            raise ValueError(f"extrinsic attractor: radius must be > 0 (or None), got {radius}")
        self.register_buffer("causes", torch.tensor([c for c, j in enumerate(links) if j >= 0]))
        self.register_buffer("links", torch.tensor([j for j in links if j >= 0]))
        self.gain, self.entity, self.max_speed, self.detach_target = gain, entity, max_speed, detach_target
        self.radius = radius

    def forward(self, x: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        v = v.detach() if self.detach_target else v
        target = v[:, 0].index_select(1, self.causes)  # (B, C', 2)
        pos = x[:, self.entity].index_select(1, self.links)[..., :2]  # (B, C', 2)
        diff = target - pos
        pull = self.gain * (diff if self.radius is None else saturate(diff, self.radius))
        if self.max_speed is not None:
            speed = pull.norm(dim=-1, keepdim=True)
            pull = pull * (self.max_speed / speed.clamp_min(self.max_speed))
        if v.shape[1] > 1:
            pull = pull + v[:, 1].index_select(1, self.causes)
        return position_force(x, self.entity, pull, self.links)


class LinkAttractor(nn.Module):
    r"""Pull one link's position toward another link's believed position: ``f_i = k (p_j − p_i)``.

    For interactions inside one extrinsic unit, e.g. one's hand toward the believed elbow of another agent
    modelled as a parallel pathway (``fig:others_body``). The target link is taken as given (detached), like
    an obstacle in :class:`Repulsion`: the intention moves the self, not the belief about the other.

    Args:
        link, target: the pulled link and the link it is pulled to; gain: ``k``;
        entity, target_entity: their entities.
    """

    def __init__(self, link: int, target: int, gain: float = 1.0, entity: int = 0, target_entity: int = 0):
        super().__init__()
        self.register_buffer("index", torch.tensor([link]))
        self.link, self.target, self.gain, self.entity, self.target_entity = link, target, gain, entity, target_entity

    def forward(self, x: torch.Tensor, v=None) -> torch.Tensor:
        pull = self.gain * (x[:, self.target_entity, self.target, :2].detach() - x[:, self.entity, self.link, :2])
        return position_force(x, self.entity, pull[:, None], self.index)


class Repulsion(nn.Module):
    r"""Push every link out of a disc around obstacle causes, at the link's point closest to the obstacle.

    For link ``j`` from its start ``a`` (the parent's end, or the base) to its end ``b``, the closest
    point to obstacle ``o`` is ``c = a + t (b − a)`` with ``t = clamp((o − a)·(b − a) / |b − a|², 0, 1)``.
    The push there is ``k (c − o)/|c − o| · max(0, 1 − |c − o| / r)``, shared between the two ends as a
    rigid link shares a force at ``c``: ``t`` of it moves the end, ``1 − t`` the start. So a long link
    whose middle sweeps across an obstacle is pushed as soon as any part of it is inside the disc. A
    joint is pushed once: a link whose closest point is its start (``t = 0``) leaves it to its parent.

    Args:
        obstacles: indices of the obstacle causes in ``ṽ (B, Kv, C, 2)``.
        radius: ``r`` (model units); gain: ``k``.
        parent_index: ``(L,)`` parent of each link + 1 (0 = base).
        base: ``(2,)`` position of the base (the start of the root links), default the origin.
    """

    def __init__(
        self,
        obstacles: Sequence[int],
        radius: float,
        gain: float,
        parent_index: torch.Tensor,
        entity: int = 0,
        base: Sequence[float] = (0.0, 0.0),
    ):
        super().__init__()
        self.register_buffer("obstacles", torch.tensor(list(obstacles)))
        self.register_buffer("parent_index", parent_index.clone())
        # the links whose start is a parent link's end (a root's start is the base, which does not move) and
        # those parents, as indices: a boolean mask would index with an output shape that depends on values,
        # which inductor cannot compile (compile_update)
        children = (parent_index > 0).nonzero()[:, 0]
        self.register_buffer("child_links", children, persistent=False)
        self.register_buffer("child_parents", parent_index[children] - 1, persistent=False)
        self.register_buffer("base", torch.as_tensor(base, dtype=torch.get_default_dtype()))
        self.radius, self.gain, self.entity = radius, gain, entity

    def forward(self, x: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        obstacles = v[:, 0].index_select(1, self.obstacles).detach().unsqueeze(1)  # (B, 1, O, 2)
        ends = x[:, self.entity, :, :2]  # (B, L, 2)
        base = self.base.to(ends).expand_as(ends[:, :1])
        starts = torch.cat([base, ends], dim=1).index_select(1, self.parent_index)
        t, closest = closest_points_on_segments(starts.unsqueeze(2), ends.unsqueeze(2), obstacles)  # (B, L, O, ·)
        diff = closest - obstacles  # from each obstacle to each link's closest point
        dist = diff.norm(dim=-1, keepdim=True).clamp_min(1e-6)
        # a link whose closest point is its start (t = 0) leaves that joint to its parent, whose end it is
        push = self.gain * torch.relu(1 - dist / self.radius) * diff / dist * (t > 0)
        at_end, at_start = (t * push).sum(2), ((1 - t) * push).sum(2)  # (B, L, 2)
        at_parents = at_end.index_add(1, self.child_parents, at_start.index_select(1, self.child_links))
        return position_force(x, self.entity, at_parents)


class _PathAttractor(nn.Module):
    r"""A first-order extrinsic attractor that moves a link along a path (``fig:example_circular``):
    ``f = s t(p) + k (c(p) − p)``, with ``c(p)`` the path's point closest to the link's position ``p`` and
    ``t(p)`` the path's unit tangent there. The first term drives the motion along the path at speed ``s``,
    the second pulls the link back onto it; the velocity belief of the link follows ``f``.
    """

    def __init__(self, link: int, speed: float, gain: float, entity: int = 0):
        super().__init__()
        if gain < 0:
            raise ValueError(f"path attractor: gain must be >= 0, got {gain}")
        self.register_buffer("index", torch.tensor([link]))
        self.link, self.speed, self.gain, self.entity = link, speed, gain, entity

    def closest_and_tangent(self, p: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        raise NotImplementedError

    def forward(self, x: torch.Tensor, v=None) -> torch.Tensor:
        p = x[:, self.entity, self.link, :2]  # (B, 2)
        closest, tangent = self.closest_and_tangent(p)
        f = self.speed * tangent + self.gain * (closest - p)
        return position_force(x, self.entity, f[:, None], self.index)


class LineAttractor(_PathAttractor):
    """Move ``link`` along the straight line through ``origin`` in ``direction`` at ``speed`` (model units)."""

    def __init__(
        self, link: int, origin: Sequence[float], direction: Sequence[float], speed: float, gain: float = 1.0, entity: int = 0
    ):
        super().__init__(link, speed, gain, entity)
        direction = torch.as_tensor(direction, dtype=torch.get_default_dtype())
        if direction.shape != (2,) or float(direction.norm()) == 0:
            raise ValueError(f"line attractor: direction must be a non-zero 2-vector, got {direction.tolist()}")
        self.register_buffer("origin", torch.as_tensor(origin, dtype=torch.get_default_dtype()))
        self.register_buffer("direction", direction / direction.norm())

    def closest_and_tangent(self, p):
        d = self.direction.to(p)
        along = ((p - self.origin.to(p)) * d).sum(-1, keepdim=True)
        return self.origin.to(p) + along * d, d.expand_as(p)


class CircleAttractor(_PathAttractor):
    """Move ``link`` around the circle (``centre``, ``radius``) at ``speed``, counter-clockwise unless ``clockwise``."""

    def __init__(
        self,
        link: int,
        centre: Sequence[float],
        radius: float,
        speed: float,
        gain: float = 1.0,
        clockwise: bool = False,
        entity: int = 0,
    ):
        super().__init__(link, speed, gain, entity)
        if radius <= 0:
            raise ValueError(f"circle attractor: radius must be > 0, got {radius}")
        self.register_buffer("centre", torch.as_tensor(centre, dtype=torch.get_default_dtype()))
        self.radius, self.sign = radius, -1.0 if clockwise else 1.0

    def closest_and_tangent(self, p):
        r = p - self.centre.to(p)
        u = r / r.norm(dim=-1, keepdim=True).clamp_min(1e-9)
        tangent = self.sign * torch.stack([-u[:, 1], u[:, 0]], -1)
        return self.centre.to(p) + self.radius * u, tangent


class SumDynamics(nn.Module):
    """``f = Σₖ fₖ(x, v)``: several attractors acting on the same unit."""

    def __init__(self, parts: Sequence[nn.Module]):
        super().__init__()
        self.parts = nn.ModuleList(parts)

    def forward(self, x: torch.Tensor, v: torch.Tensor | None) -> torch.Tensor:
        if not self.parts:  # nothing acts: no motion
            return torch.zeros_like(x)
        if len(self.parts) == 1:
            return self.parts[0](x, v)
        return torch.stack([f(x, v) for f in self.parts]).sum(0)
