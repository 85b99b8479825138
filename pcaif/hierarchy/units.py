"""Building the two units of an IE hierarchy, and extrinsic dynamics (attractors, repulsion)."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn
from torch.func import jvp

from ..core.precision import Precision
from ..core.unit import Prior, Unit
from ..kinematics.planar import closest_points_on_segments
from .ie import EXTRINSIC_DIM, PlanarIE

__all__ = [
    "IELink",
    "ie_units",
    "ExtrinsicAttractor",
    "LinkAttractor",
    "LineAttractor",
    "CircleAttractor",
    "OrientationHold",
    "Repulsion",
    "ObstacleDepth",
    "SumDynamics",
]


def position_force(x: torch.Tensor, entity: int, force: torch.Tensor, links: torch.Tensor | None = None) -> torch.Tensor:
    """Extrinsic dynamics that act on link positions only: zeros shaped like ``x (B, E, L, 4)``, with
    ``force (B, n, 2)`` added to the positions of ``links (n,)`` of ``entity`` (summed where a link repeats),
    or ``force (B, L, 2)`` on every link when ``links`` is ``None``. Written without in-place ops, so that
    ``torch.func.jvp`` can differentiate it."""
    force = torch.cat([force, torch.zeros_like(force)], dim=-1)
    ent = force if links is None else torch.zeros_like(x[:, entity]).index_add(1, links, force)
    return torch.cat([torch.zeros_like(x[:, :entity]), ent.unsqueeze(1), torch.zeros_like(x[:, entity + 1 :])], dim=1)


class IELink(nn.Module):
    """The extrinsic unit's prior: ``ηₓ,e = T(μ_i)ᵀ μ_e[parents]``, computed from both units' beliefs.

    With ``orders = 2`` the link also predicts the motion of the frames from the motion of the angles
    and of the parents (the directional derivative along ``(μ_i', μ_e')``, by ``torch.func.jvp``), so
    that an extrinsic velocity (a first-order attractor) reaches the intrinsic velocity directly.
    ``orders = 1`` is ``eq:kin_lkh`` as written.
    """

    def __init__(self, ie: PlanarIE, intrinsic: str, extrinsic: str, orders: int = 1):
        super().__init__()
        if orders not in (1, 2):
            raise ValueError(f"IE link: orders must be 1 or 2, got {orders}")
        self.ie, self.intrinsic, self.extrinsic, self.orders = ie, intrinsic, extrinsic, orders

    def forward(self, beliefs) -> torch.Tensor:
        mu_i, mu_e = beliefs[self.intrinsic][0], beliefs[self.extrinsic][0]
        if self.orders == 1:
            return self.ie(mu_i[:, 0], mu_e[:, 0])
        pred, motion = jvp(self.ie, (mu_i[:, 0], mu_e[:, 0]), (mu_i[:, 1], mu_e[:, 1]))
        return torch.stack([pred, motion], dim=1)  # (B, 2, E, L, 4)


def ie_units(
    ie: PlanarIE,
    init_angles: torch.Tensor,
    pi_extrinsic: Precision,
    *,
    names: tuple[str, str] = ("intrinsic", "extrinsic"),
    link_orders: int = 1,
    intrinsic: dict | None = None,
    extrinsic: dict | None = None,
    batch_size: int = 1,
) -> tuple[Unit, Unit]:
    """The intrinsic unit (angles ``(E, L)``) and the extrinsic unit (frames ``(E, L, 4)``) of a body.

    Args:
        ie: the transformations.
        init_angles: ``(E, L)`` initial angles (radians) of every entity; the extrinsic beliefs start at
            the consistent frames.
        pi_extrinsic: ``Π_e`` of ``ε_e = μ_e − T(μ_i)ᵀ μ_e[parents]``.
        link_orders: 1 links the positions only (``eq:kin_lkh``), 2 also their velocities (:class:`IELink`).

        intrinsic, extrinsic: further :class:`~pcaif.Unit` arguments (likelihoods, dynamics, causes…).
    """
    entities, links = init_angles.shape
    unit_i = Unit(names[0], (entities, links), init_state=init_angles, batch_size=batch_size, **(intrinsic or {}))
    unit_e = Unit(
        names[1],
        (entities, links, EXTRINSIC_DIM),
        init_state=ie.chain_from_angles(init_angles).detach(),
        prior_x=Prior(pi_extrinsic, mean=IELink(ie, *names, orders=link_orders)),
        batch_size=batch_size,
        **(extrinsic or {}),
    )
    return unit_i, unit_e


class ExtrinsicAttractor(nn.Module):
    r"""Pull chosen links' positions toward hidden-cause targets: ``f = k (v − p) + v'``.

    The cause path ``ṽ (B, Kv, C, 2)`` holds target positions; cause ``c`` attracts link ``links[c]``
    of entity ``entity``. With two cause orders the target's velocity is added (as in
    :class:`~pcaif.Attractor`), so moving targets are followed without lag.

    With ``max_speed`` the pull saturates, ``k (v − p) · min(1, s / (k |v − p|))``: far from the target
    the link's belief moves at speed ``s`` (so the rest of the hierarchy keeps up with it and the IE
    errors stay small), near it the pull is the linear one, with a high gain ``k`` for a fast final approach.

    The target is taken as given by default (``detach_target``): the attractor's energy has no gradient
    on the cause, so the agent does not explain a lagging hand by believing the target closer to it (that
    bias halved a moving target's believed velocity and left static reaches short of the target).

    Args:
        links: link index for each attracting cause (``-1`` entries are skipped: obstacles).
        gain: ``k``; entity: which entity's links are pulled.
        max_speed: ``s`` (model units per unit time), ``None`` for the linear pull.
        detach_target: no gradient from the attractor to the target causes.
    """

    def __init__(
        self,
        links: Sequence[int],
        gain: float = 1.0,
        entity: int = 0,
        max_speed: float | None = None,
        detach_target: bool = True,
    ):
        super().__init__()
        if max_speed is not None and max_speed <= 0:
            raise ValueError(f"extrinsic attractor: max_speed must be > 0 (or None), got {max_speed}")
        self.register_buffer("causes", torch.tensor([c for c, j in enumerate(links) if j >= 0]))
        self.register_buffer("links", torch.tensor([j for j in links if j >= 0]))
        self.gain, self.entity, self.max_speed, self.detach_target = gain, entity, max_speed, detach_target

    def forward(self, x: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        v = v.detach() if self.detach_target else v
        target = v[:, 0].index_select(1, self.causes)  # (B, C', 2)
        pos = x[:, self.entity].index_select(1, self.links)[..., :2]  # (B, C', 2)
        pull = self.gain * (target - pos)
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
        parents = self.parent_index - 1
        has_parent = parents >= 0  # a root link's start is the base, which does not move
        return position_force(x, self.entity, at_end.index_add(1, parents[has_parent], at_start[:, has_parent]))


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
        starts, ends = self.ie.parent_frames(frames)[..., :2], frames[..., :2]
        _, closest = closest_points_on_segments(starts.unsqueeze(2), ends.unsqueeze(2), obstacles)  # (B, L, O, 2)
        dist = (closest - obstacles).square().sum(-1).clamp_min(1e-12).sqrt()  # a norm with a gradient at 0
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
        return torch.stack([f(x, v) for f in self.parts]).sum(0)
