r"""Intentions in the intrinsic domain: a potential posture of the whole chain that puts a link on a target.

The extrinsic attractor (:class:`~pcaif.hierarchy.ExtrinsicAttractor`) pulls the hand along a straight
Cartesian line; at a stretched posture (a kinematic singularity) that pull has no component the joints can
follow, and a target behind the base is approached through the base. The paper's alternative is an
intention over the intrinsic domain (``eq:attr`` with a potential configuration): here that configuration
is a hidden cause ``θ*`` of the intrinsic unit, inferred like any cause by descending the free energy,

* :class:`PostureReach`, a :class:`~pcaif.Constraint`: the forward kinematics of ``θ*`` put link ``j`` on
  target ``c``, ``ε = (x(θ*)ⱼ − v_c) / R`` (``R`` the reach of link ``j``, so that the error and its
  precision are dimensionless and one precision serves every body);
* :class:`PostureLimits`, a :class:`~pcaif.Constraint`: ``θ*`` inside the joint limits;

and :class:`PostureAttractor` is the intrinsic unit's dynamics, ``f(θ, θ*) = k (θ* − θ)`` capped at a joint
speed: the angles move straight in joint space, so the arm folds on its way instead of the hand pulling it
through a singularity. ``θ*`` starts at a bent posture (:func:`bent_posture`), away from the singular
stretched ones, and follows a moving target continuously.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn
from torch.func import jvp

from .ie import PlanarIE

MOTION_COST = 0.01  #: per rad² of mean joint motion, against a reach error (in reach units) squared: 1 rad ≈ 0.1 R
REFINE_STEPS = 20  #: damped Gauss–Newton steps that take a sampled posture onto its targets
REFINE_CANDIDATES = 16  #: the best sampled postures that are refined before the best of them is chosen

__all__ = [
    "PostureAttractor",
    "PostureLimits",
    "PostureReach",
    "TrackVelocity",
    "bent_posture",
    "link_reach",
    "refined_posture",
    "sampled_posture",
]


def link_reach(ie: PlanarIE, link: int) -> float:
    """The sum of the lengths from the base to the end of ``link``: how far it can reach."""
    ancestors = ie.body.ancestors[link]  # (L,) 1 on the link and its ancestors
    return float((ancestors * ie.lengths.detach().cpu()).sum())


def bent_posture(limits: torch.Tensor, root: torch.Tensor | Sequence[float], parents: Sequence[int]) -> torch.Tensor:
    """A posture away from the singular (stretched) ones, where a potential posture starts.

    Every non-root joint bends by ``2π / (n + 1)`` (``n`` the number of links on the longest chain), so a
    chain curls toward a regular polygon and its end lies well inside the workspace; roots keep ``root``.
    Each angle is then clipped into ``limits`` ``(L, 2)`` (radians); where the limits exclude the bend, the
    joint takes the middle of its range.

    Returns:
        ``(L,)`` radians.
    """
    limits = torch.as_tensor(limits, dtype=torch.get_default_dtype())
    depth = 1
    for j in range(len(parents)):  # the longest chain
        n, k = 1, parents[j]
        while k != -1:
            n, k = n + 1, parents[k]
        depth = max(depth, n)
    bend = torch.full((len(parents),), 2 * math.pi / (depth + 1))
    posture = torch.where(torch.tensor(parents) == -1, torch.as_tensor(root, dtype=bend.dtype), bend)
    lo, hi = limits[:, 0], limits[:, 1]
    middle = 0.5 * (lo + hi)
    inside = (posture >= lo) & (posture <= hi)
    return torch.where(inside, posture, torch.where(hi - lo > 0.2, posture.clamp(lo + 0.1, hi - 0.1), middle))


def sampled_posture(
    ie: PlanarIE,
    links: Sequence[int],
    targets: torch.Tensor,
    limits: torch.Tensor,
    candidates: torch.Tensor,
    samples: int,
    generator: torch.Generator,
    start: torch.Tensor | None = None,
    motion_cost: float = MOTION_COST,
    refine: int = REFINE_STEPS,
) -> torch.Tensor:
    """Where each agent's potential posture starts: of ``candidates`` ``(N, L)`` and ``samples`` postures drawn
    uniformly inside ``limits`` ``(L, 2)`` (each clipped to ±π), the one whose links come closest to their
    targets ``(B, C', 2)`` (a sum of squared distances over the reach of each link), plus ``motion_cost``
    times the mean squared joint motion from ``start`` ``(L,)`` (radians): of two postures that reach, the
    nearer one (the elbow that need not swing over). With ``refine`` > 0 the ``REFINE_CANDIDATES`` best are
    each taken onto their targets by ``refine`` damped Gauss–Newton steps (:func:`refined_posture`) and the
    one of least cost among them is chosen: the nearest posture that reaches, not the nearest sample.

    Gradient descent on the reach error alone finds the nearest local minimum, and with joint limits that
    may be a posture pressed against a limit on the wrong side; starting from the best of a few hundred
    postures (one batched forward kinematics) puts it in the right basin. A sample is still off its target
    by about the spacing of the samples, so comparing unrefined samples may pick the other elbow, and the
    cause's gradient descent closes that gap slowly where the reach error is flat (``J ≈ 0`` in a
    direction: near a stretched or folded posture); hence the refinement here.

    Returns:
        ``(B, L)`` radians.
    """
    lo, hi = limits[:, 0].clamp_min(-math.pi), limits[:, 1].clamp_max(math.pi)
    drawn = lo + torch.rand((samples, len(lo)), generator=generator, dtype=lo.dtype) * (hi - lo)
    postures = torch.cat([candidates.to(drawn), drawn])  # (N, L)
    reach = torch.tensor([link_reach(ie, j) for j in links], dtype=postures.dtype)

    def cost(theta, goal):  # (M, N, L), (M, C', 2) -> (M, N)
        with torch.no_grad():
            ends = ie.chain_from_angles(theta.to(ie.lengths))[..., :2][..., list(links), :].to(theta)  # (M, N, C', 2)
            out = (((ends - goal.to(ends).unsqueeze(1)) / reach.unsqueeze(-1)) ** 2).sum((-1, -2))
            if start is not None:
                out = out + motion_cost * ((theta - start.to(theta)) ** 2).mean(-1)
            return out

    scores = cost(postures.unsqueeze(0), targets)  # (B, N)
    if refine <= 0:
        return postures[scores.argmin(dim=1)]
    # the best few, each refined onto its targets, and of those the one of least cost: the nearest that reaches
    best = scores.topk(min(REFINE_CANDIDATES, len(postures)), dim=1, largest=False).indices  # (B, M)
    batch, m = best.shape
    goal = targets.unsqueeze(1).expand(batch, m, *targets.shape[1:]).reshape(batch * m, *targets.shape[1:])
    refined = refined_posture(ie, links, goal, limits, postures[best].reshape(batch * m, -1), refine).reshape(batch, m, -1)
    return refined[torch.arange(batch), cost(refined, targets).argmin(dim=1)]


def refined_posture(
    ie: PlanarIE, links: Sequence[int], targets: torch.Tensor, limits: torch.Tensor, posture: torch.Tensor, steps: int
) -> torch.Tensor:
    r"""``steps`` damped Gauss–Newton (Levenberg–Marquardt) steps of the reach error ``ε(θ) = (x(θ)ⱼ − v) / R_j``
    (:class:`PostureReach`'s) from ``posture`` ``(B, L)``, each clipped into ``limits`` ``(L, 2)``:

    ``θ ← clip(θ − (JᵀJ + λ I)⁻¹ Jᵀ ε)``, ``J = ∂ε/∂θ`` (one jvp per joint), ``λ = 10⁻³ + |ε|²``,

    the damping growing with the error (far from the target the step is a short gradient step, near it a
    Newton step: quadratic convergence where ``J`` has full rank, and a bounded step where it has not).
    A step that does not lower ``|ε|²`` is not taken (that agent keeps its posture). Without gradients:
    it only chooses where the belief starts.

    Returns:
        ``(B, L)`` radians.
    """
    lo, hi = limits[:, 0].to(posture), limits[:, 1].to(posture)
    reach = torch.tensor([link_reach(ie, j) for j in links], dtype=posture.dtype, device=posture.device)[:, None]  # (C', 1)
    index = torch.tensor(list(links), device=ie.lengths.device)  # (C',): the reaching links, beside the lengths
    targets = targets.to(posture)

    def error(theta):  # (B, L) -> (B, 2 C')
        ends = ie.chain_from_angles(theta.to(ie.lengths))[..., :2].index_select(-2, index).to(theta)
        return ((ends - targets) / reach).flatten(1)

    eye = torch.eye(posture.shape[-1], dtype=posture.dtype, device=posture.device)
    theta = posture.detach().clone()
    with torch.no_grad():
        for _ in range(steps):
            eps = error(theta)
            cols = [jvp(error, (theta,), (eye[j].expand_as(theta),))[1] for j in range(theta.shape[-1])]
            jac = torch.stack(cols, dim=-1)  # (B, 2 C', L)
            sq = (eps**2).sum(-1)  # (B,)
            damping = (1e-3 + sq)[:, None, None] * eye
            step = torch.linalg.solve(jac.mT @ jac + damping, (jac.mT @ eps.unsqueeze(-1))).squeeze(-1)
            trial = torch.minimum(torch.maximum(theta - step, lo), hi)
            better = (error(trial) ** 2).sum(-1) < sq
            theta = torch.where(better.unsqueeze(-1), trial, theta)
    return theta


class PostureReach(nn.Module):
    r"""``ε = (x(θ*)ⱼ − v_c) / R_j`` for each target ``c`` and its link ``j``: the error of a :class:`~pcaif.Constraint`.

    ``θ*`` is the intrinsic unit's hidden cause ``(B, Kv, E, L)`` (its 0th order, of ``entity``), ``v`` the
    extrinsic unit's causes ``(B, Kv, C, 2)``, taken as given (detached): the intention moves the posture,
    not the belief about the target. ``x(θ*)`` is the forward kinematics of the same
    :class:`~pcaif.hierarchy.PlanarIE` as the IE link (learned lengths or weights included).

    With ``orders = 2`` the error also holds in motion: ``ε' = (J(θ*) θ*' − v_c') / R_j``, the velocity of the
    posture's link end (a jvp of the forward kinematics along ``θ*'``, the cause's first order) against the
    target's believed velocity. It infers ``θ*'`` (``J θ*' = v'`` in the least-squares sense), so the
    posture's path moves with a moving target instead of trailing it, and :class:`PostureAttractor` adds
    ``θ*'`` to its pull as :class:`~pcaif.hierarchy.ExtrinsicAttractor` adds ``v'``. It needs two cause orders
    in both units.

    Args:
        ie: the body's transformations.
        links: the link of each target; causes: the extrinsic cause of each target.
        intrinsic, extrinsic: the units' names.
        orders: 1, or 2 for the motion error too (the output is then ``(B, 2, C', 2)``).
    """

    def __init__(
        self,
        ie: PlanarIE,
        links: Sequence[int],
        causes: Sequence[int],
        intrinsic: str = "intrinsic",
        extrinsic: str = "extrinsic",
        entity: int = 0,
        orders: int = 1,
    ):
        super().__init__()
        if len(links) != len(causes) or not links:
            raise ValueError(f"posture reach: one link per target cause, got links {list(links)} and causes {list(causes)}")
        if orders not in (1, 2):
            raise ValueError(f"posture reach: orders must be 1 or 2, got {orders}")
        self.ie, self.intrinsic, self.extrinsic, self.entity, self.orders = ie, intrinsic, extrinsic, entity, orders
        self.register_buffer("links", torch.tensor(list(links)))
        self.register_buffer("causes", torch.tensor(list(causes)))
        self.register_buffer("chains", ie.body.ancestors[list(links)].clone())  # (C', L): each link and its ancestors

    def _ends(self, posture: torch.Tensor) -> torch.Tensor:
        return self.ie.chain_from_angles(posture)[..., :2].index_select(1, self.links)  # (B, C', 2)

    def forward(self, beliefs) -> torch.Tensor:
        posture = beliefs[self.intrinsic][1][:, :, self.entity]  # (B, Kv, L)
        targets = beliefs[self.extrinsic][1].index_select(2, self.causes).detach()  # (B, Kv, C', 2)
        reach = (self.chains.to(posture) @ self.ie.lengths.to(posture)).unsqueeze(-1)  # (C', 1): follows learned lengths
        if self.orders == 1:
            return (self._ends(posture[:, 0]) - targets[:, 0]) / reach
        if posture.shape[1] < 2 or targets.shape[1] < 2:
            raise ValueError(
                f"posture reach: orders 2 needs two cause orders in '{self.intrinsic}' and '{self.extrinsic}', "
                f"got {posture.shape[1]} and {targets.shape[1]}"
            )
        ends, velocity = jvp(self._ends, (posture[:, 0],), (posture[:, 1],))
        return torch.stack([ends - targets[:, 0], velocity - targets[:, 1]], dim=1) / reach


class PostureLimits(nn.Module):
    """``ε = θ* − clamp(θ*, lo, hi)``: the potential posture inside the joint limits (a one-sided wall)."""

    def __init__(self, lower: torch.Tensor, upper: torch.Tensor, unit: str = "intrinsic"):
        super().__init__()
        self.register_buffer("lower", torch.as_tensor(lower, dtype=torch.get_default_dtype()))
        self.register_buffer("upper", torch.as_tensor(upper, dtype=torch.get_default_dtype()))
        self.unit = unit

    def forward(self, beliefs) -> torch.Tensor:
        posture = beliefs[self.unit][1][:, 0]  # (B, E, L)
        return posture - torch.minimum(torch.maximum(posture, self.lower), self.upper)


class PostureAttractor(nn.Module):
    r"""The intrinsic unit's dynamics: the angles toward the potential posture ``θ*``, as fast as the joints can stop.

    ``f = k Δ · min(1, s / (k ‖Δ‖_∞))`` with ``Δ = θ* − θ`` (``θ*`` taken as given: the dynamics do not pull
    the intention back toward the current posture): a straight line in joint space, no joint faster than
    ``s`` radians per unit time. With ``max_accel`` ``α`` (per joint) each joint's speed is also capped at
    ``√(2 α |Δ_j|)``, the speed from which it can still brake to rest at ``θ*_j`` with deceleration ``α``:
    a joint driven by a torque is asked for no motion its actuator cannot stop. With a cause path
    ``[θ*, θ*']`` the posture's own velocity is added, ``f + θ*'``: the angles follow a moving posture
    without lag.

    Args:
        gain: ``k`` (per unit time); max_speed: ``s`` (``None``: no cap); max_accel: ``(L,)`` or a scalar
            (``None``: no braking cap).
    """

    def __init__(self, gain: float, max_speed: float | None = None, max_accel: torch.Tensor | float | None = None):
        super().__init__()
        if gain <= 0 or (max_speed is not None and max_speed <= 0):
            raise ValueError(f"posture attractor: gain and max_speed must be > 0, got {gain}, {max_speed}")
        accel = max_accel
        if accel is not None and not isinstance(accel, torch.Tensor):
            accel = torch.as_tensor(accel, dtype=torch.get_default_dtype())
        if accel is not None and not bool((accel > 0).all()):
            raise ValueError(f"posture attractor: max_accel must be > 0, got {max_accel}")
        self.gain, self.max_speed = gain, max_speed
        self.register_buffer("max_accel", accel)

    def forward(self, x: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        v = v.detach()
        delta = v[:, 0] - x  # (B, E, L)
        pull = self.gain * delta
        if self.max_speed is not None:
            fastest = pull.abs().amax(dim=-1, keepdim=True)
            pull = pull * (self.max_speed / fastest.clamp_min(self.max_speed))
        if self.max_accel is not None:  # the braking cap, where it binds (the linear pull is slower near θ*)
            stoppable = (2 * self.max_accel.to(delta) * delta.abs()).clamp_min(1e-12).sqrt()
            pull = torch.where(pull.abs() > stoppable, stoppable * torch.sign(pull), pull)
        if v.shape[1] > 1:  # the posture's own motion, fed forward (a moving target's)
            pull = pull + v[:, 1]
        return pull


class TrackVelocity(nn.Module):
    r"""Second-order dynamics from a first-order field: ``θ'' = λ (f(θ, ṽ) − θ')``, the velocity relaxing to ``f``.

    A torque sets an acceleration, so an intention for torque-driven joints is a prior on the acceleration.
    A first-order field ``θ' = f(θ)`` predicts the acceleration only along the believed motion
    (``∂f/∂θ · θ'``): an arm held at rest short of ``θ*``, its belief moving, is told to *decelerate*, and the
    reflex (which follows the believed acceleration) stops it there. Here the acceleration is asked of the
    velocity's *error* against the field instead, so a joint at rest short of ``θ*`` is accelerated toward it;
    with :class:`PostureAttractor` as ``f`` this is a joint-space PD with the attractor's speed and braking caps.
    With a linear ``f = k Δ``, ``θ'' = λk Δ − λ θ'``: a spring of ``ω² = λk`` and damping ratio ``½√(λ/k)``.

    Args:
        field: ``f(θ (B, *S), ṽ) -> (B, *S)``.
        rate: ``λ`` (per unit time).
    """

    order = 2  #: it reads the angle and the velocity (:class:`~pcaif.Unit`'s ``dynamics.order``)

    def __init__(self, field: nn.Module, rate: float):
        super().__init__()
        if not rate > 0 or not math.isfinite(rate):
            raise ValueError(f"track velocity: rate must be finite and > 0, got {rate}")
        self.field, self.rate = field, rate

    def forward(self, x: torch.Tensor, v: torch.Tensor | None) -> torch.Tensor:
        return self.rate * (self.field(x[:, 0], v) - x[:, 1])
