r"""Paths of postures around obstacles, and an intrinsic attractor that follows one.

An extrinsic attractor pulls the hand straight at its target and a repulsion (or an obstacle
:class:`~pcaif.Constraint`) pushes the links out of the obstacles: a greedy descent of one potential,
which stops wherever the two balance. With an obstacle in the hand's way, that is in front of the
obstacle, and the arm rests there. The paper's remedy (``sec:hhm``, the *vertical* depth of a deep hybrid model) is a
higher level that "imposes a specific path to the whole kinematic chain", steering the lower-level
inference out of the local minima of the repulsive attractors.

:class:`PosturePlanner` builds such a path from the agent's own model, before it moves: a sequence of
``K + 1`` postures from the believed angles to a posture that puts a link on the believed target,
found by descending (in every batch element at once, from several starting paths) the energy

    E = w_g |p_link(θ_K) − v|² + K Σₖ |θₖ − θₖ₋₁|² + Σ_s [w_o max(0, −d_s)² + w_m max(0, m − d_s)²]
        + w_s Σₖ max(0, |θₖ − θₖ₋₁| − δ)²,

the squared distance of the last posture's link from the target, the path's "action" (smallest for
evenly spaced postures on a straight line in joint space), the clearance ``d`` of every link from every
obstacle's edge at ``samples`` postures interpolated along each step (a contact, ``d < 0``, costs
``w_o``; a pass narrower than the margin ``m`` the smaller ``w_m``), and a penalty on steps longer than ``δ``, without which the descent can jump through an
obstacle between two checked postures. Each Adam step is followed by a projection into the joint
limits. The path descent halves its restarts as it goes (successive halving: each batch element keeps the
better half after 1/10, 1/5, 1/3 and 1/2 of the steps), since the restart that ends best leads
early; the kept ones descend exactly as they would have with every restart. The path is then checked four
times as finely, and the best of each batch element is the one without contact, then with the smallest energy
(the halving keeps that one and the lowest energies).

:class:`PosturePath` is the dynamics of the intrinsic unit that follows it: its velocity prior moves
the believed angles along the path at a given speed and pulls them back onto it.
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Sequence

import torch
from torch import nn

from ..kinematics.planar import closest_points_on_segments
from ..progress import bar, phase
from .ie import PlanarIE

__all__ = ["PosturePlan", "PosturePlanner", "PosturePath"]

ADAM_BETAS, ADAM_EPS = (0.9, 0.999), 1e-8  #: the planner's Adam moments (torch.optim.Adam's defaults)
#: fractions of the path descent after which each batch element keeps the better half of its restarts. Measured on
#: ``random_reach --set mode=avoid`` (20 scenes, 12 restarts, tuning seed 0): the restart that ends with the lowest
#: energy ranked within the best 3 of 12 of its scene after 10 of 300 steps, and first after 150; on the two scenes
#: of ``tests/test_planning.py`` (4 restarts, 100 steps) halving after 6 steps lost the best one, after 10 did not.
PRUNE_AT = (1 / 10, 1 / 5, 1 / 3, 1 / 2)


@dataclasses.dataclass
class PosturePlan:
    """A planned path for every batch element.

    Attributes:
        waypoints: ``(B, K + 1, L)`` postures, the first the start.
        clearance: ``(B,)`` smallest distance of any link from any obstacle's edge along the (densely
            sampled) path; negative for a contact.
        reach_error: ``(B,)`` distance of the link from the target at the last posture.
        energy: ``(B,)`` the planning energy of the chosen path.
    """

    waypoints: torch.Tensor
    clearance: torch.Tensor
    reach_error: torch.Tensor
    energy: torch.Tensor


class PosturePlanner:
    r"""Plan a collision-free path of postures that brings one link to a target (see the module docs).

    Args:
        ie: the body's kinematics (model units).
        link: the link to bring to the target.
        radii: ``(O,)`` radius of each obstacle (model units).
        margin: clearance wanted from every obstacle's edge (model units); a path inside it costs
            ``w_m`` a squared unit, a contact (inside the radius) ``w_o``.
        lower, upper: ``(L,)`` joint limits (radians), or ``None``.
        waypoints: ``K``, steps of the path.
        samples: postures checked per step (linearly interpolated; the first is the step's start).
        max_step: ``δ``, the longest step (radians, the norm over joints) without a penalty.
        restarts: starting paths per batch element: the straight one, then ones bent at their middle by
            ``± spread`` (radians) on each joint in turn, then by random offsets of size ``spread``; each
            restart also starts its final posture from the start posture moved by its bend.
        iters, lr: Adam steps and initial learning rate (radians), per stage.
        spread: size of the restarts' bends (radians).
        goal_weight, obstacle_weight, margin_weight, step_weight: ``w_g``, ``w_o``, ``w_m``, ``w_s``: a
            contact or a long step costs more than a missed target, which costs more than a narrow pass.
            A weak step penalty lets the contact term split a path that crosses an obstacle and stretch
            the step between the halves over it.
        seed: of the bends.
        prune: halve the restarts during the path descent (:data:`PRUNE_AT`); ``False`` descends every
            restart to the end (12 restarts cost about 4 times as much).

    Raises:
        ValueError: a radius ≤ 0, a negative margin, limits of the wrong shape or with lower ≥ upper, a bad
            count or link; when called, a target or obstacles whose shapes do not fit the start's batch.
    """

    def __init__(
        self,
        ie: PlanarIE,
        link: int,
        radii: Sequence[float],
        margin: float = 0.0,
        lower: Sequence[float] | None = None,
        upper: Sequence[float] | None = None,
        *,
        waypoints: int = 40,
        samples: int = 6,
        max_step: float = 0.2,
        restarts: int = 12,
        iters: int = 300,
        lr: float = 0.05,
        spread: float = 1.5,
        goal_weight: float = 1e5,
        obstacle_weight: float = 1e6,
        margin_weight: float = 1e3,
        step_weight: float = 1e6,
        seed: int = 0,
        prune: bool = True,
    ):
        links = len(ie.body)
        if not -links <= link < links:
            raise ValueError(f"posture planner: link {link} is not a link of this {links}-link body")
        for name, value in (("waypoints", waypoints), ("samples", samples), ("restarts", restarts), ("iters", iters)):
            if value < 1:
                raise ValueError(f"posture planner: {name} must be >= 1, got {value}")
        if max_step <= 0:
            raise ValueError(f"posture planner: max_step must be > 0, got {max_step}")
        if (lower is None) != (upper is None):
            raise ValueError("posture planner: give both joint limits (lower and upper) or neither")
        self.limits = None
        if lower is not None:
            lo, hi = torch.as_tensor(lower, dtype=torch.float64), torch.as_tensor(upper, dtype=torch.float64)
            if lo.shape != (links,) or hi.shape != (links,) or not bool((lo < hi).all()):
                raise ValueError(
                    f"posture planner: need ({links},) joint limits with lower < upper, got {lo.tolist()}, {hi.tolist()}"
                )
            self.limits = (lo, hi)
        radii = torch.as_tensor(radii, dtype=torch.float64).reshape(-1)
        if not bool((radii > 0).all()):
            raise ValueError(f"posture planner: radii must be > 0, got {radii.tolist()}")
        if margin < 0:
            raise ValueError(f"posture planner: margin must be >= 0, got {margin}")
        for name, value in (("lr", lr), ("goal_weight", goal_weight), ("obstacle_weight", obstacle_weight)):
            if value <= 0:
                raise ValueError(f"posture planner: {name} must be > 0, got {value}")
        if spread < 0 or margin_weight < 0 or step_weight < 0:
            raise ValueError(
                f"posture planner: spread, margin_weight and step_weight must be >= 0, got {spread}, {margin_weight}, {step_weight}"
            )
        self.radii, self.margin = radii, margin
        self.ie, self.link = ie, link % links
        self.waypoints, self.samples, self.restarts, self.iters, self.lr, self.spread = (
            waypoints,
            samples,
            restarts,
            iters,
            lr,
            spread,
        )
        self.max_step, self.weights = max_step, (goal_weight, obstacle_weight, margin_weight, step_weight)
        self.seed, self.prune = seed, prune

    def dense(self, path: torch.Tensor, samples: int) -> torch.Tensor:
        """``(N, K + 1, L)`` → ``(N, K · samples + 1, L)``: the postures checked for contact."""
        s = torch.arange(samples, dtype=path.dtype, device=path.device) / samples
        steps = path[:, :-1, None] + s[:, None] * (path[:, 1:, None] - path[:, :-1, None])  # (N, K, S, L)
        return torch.cat([steps.flatten(1, 2), path[:, -1:]], dim=1)

    def terms(
        self, path: torch.Tensor, target: torch.Tensor, obstacles: torch.Tensor, samples: int | None = None
    ) -> dict[str, torch.Tensor]:
        """The energy's terms ``(N,)`` of paths ``(N, K + 1, L)`` for targets ``(N, 2)`` and obstacles ``(N, O, 2)``,
        the obstacles checked at ``samples`` postures a step (default the planner's)."""
        n, points, links = path.shape
        end = self.segments(path[:, -1])[1][:, self.link]
        dense = self.dense(path, samples or self.samples)
        steps = (path[:, 1:] - path[:, :-1]).norm(dim=-1)  # (N, K)
        with torch.no_grad():
            clearance = self.clearance(dense, obstacles)  # (N, P, L, O)
        return {
            "goal": (end - target).square().sum(-1),
            "action": (points - 1) * steps.square().sum(-1),
            "long_steps": torch.relu(steps - self.max_step).square().sum(-1),
            **self.obstacle_terms(dense, obstacles, clearance),
            "clearance": clearance.amin((1, 2, 3)),
        }

    def obstacle_terms(self, dense: torch.Tensor, obstacles: torch.Tensor, clearance: torch.Tensor) -> dict[str, torch.Tensor]:
        """``contact`` and ``narrow`` ``(N,)`` of postures ``dense (N, P, L)``, given their ``clearance (N, P, L, O)``
        computed without a graph. Both are 0, with a zero gradient, at a posture whose every link is at least
        ``margin`` from every obstacle, so only the other postures are computed again with their graph (a path
        passes near an obstacle at a few of its postures)."""
        near = (clearance < self.margin).flatten(2).any(-1)  # (N, P)
        rows, points = near.nonzero(as_tuple=True)
        close = self.clearance(dense[rows, points].unsqueeze(1), obstacles[rows])  # (M, 1, L, O)
        zeros = dense.new_zeros(dense.shape[0])
        return {
            "contact": zeros.index_add(0, rows, torch.relu(-close).square().sum((1, 2, 3))),
            "narrow": zeros.index_add(0, rows, torch.relu(self.margin - close).square().sum((1, 2, 3))),
        }

    def clearance(self, postures: torch.Tensor, obstacles: torch.Tensor) -> torch.Tensor:
        """``(N, P, L, O)``: distance from each link of ``postures (N, P, L)`` (the segment from its parent's
        end, or the base, to its end) to the edge of each obstacle ``(N, O, 2)``; negative inside it."""
        starts, ends = self.segments(postures)  # (N, P, L, 2) each
        # the closest point start + t (end − start) of each segment, t in [0, 1], written per coordinate: sums over
        # a last axis of 2 cost more than the products (this is most of a plan's time)
        (ax, ay), (bx, by) = starts.unsqueeze(-1).unbind(-2), ends.unsqueeze(-1).unbind(-2)  # (N, P, L, 1) each
        dx, dy = bx - ax, by - ay
        qx, qy = obstacles[:, None, None, :, 0] - ax, obstacles[:, None, None, :, 1] - ay  # (N, P, L, O): point − start
        t = ((qx * dx + qy * dy) / (dx * dx + dy * dy).clamp_min(1e-12)).clamp(0, 1)
        ex, ey = qx - t * dx, qy - t * dy  # point − closest
        dist = (ex * ex + ey * ey).clamp_min(1e-12).sqrt()  # a norm with a gradient at 0
        return dist - self.radii.to(dist)

    def segments(self, postures: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(starts, ends)``, each ``(…, L, 2)``: where each link of ``postures (…, L)`` begins (its parent's end,
        or the base) and ends. For roto-translation kinematics in closed form, ``φ = φ₀ + A θ`` and
        ``p = p₀ + A (l [cos φ, sin φ])`` (``A`` the ancestor-or-self matrix), which equals the
        repeated transforms of :meth:`~pcaif.hierarchy.PlanarIE.chain_from_angles`; with learned
        weights, those transforms."""
        ie = self.ie
        if ie.weights is not None:
            frames = ie.chain_from_angles(postures)  # (…, L, 4)
            return ie.parent_frames(frames)[..., :2], frames[..., :2]
        ancestors, base = ie.body.ancestors.to(postures), ie.base.to(postures)
        phi = postures @ ancestors.T + torch.atan2(base[3], base[2])  # (…, L)
        steps = torch.stack([phi.cos(), phi.sin()], -1) * ie.lengths.to(postures).unsqueeze(-1)  # (…, L, 2)
        ends = base[:2] + torch.einsum("jk,...kd->...jd", ancestors, steps)
        starts = torch.cat([base[:2].expand_as(ends[..., :1, :]), ends], dim=-2).index_select(-2, ie.parent_index)
        return starts, ends

    def energy(self, terms: dict[str, torch.Tensor]) -> torch.Tensor:
        w_goal, w_obstacle, w_margin, w_step = self.weights
        e = w_goal * terms["goal"] + terms["action"] + w_step * terms["long_steps"]
        return e + w_obstacle * terms["contact"] + w_margin * terms["narrow"]

    def bends(self, start: torch.Tensor) -> torch.Tensor:
        """``(R · B, L)`` posture offsets of the restarts: none for the first, then ``± spread`` on one joint at a
        time, then random ones of size ``spread``."""
        links = start.shape[1]
        axes = self.spread * torch.eye(links, dtype=torch.float64)
        gen = torch.Generator().manual_seed(self.seed)
        extra = max(0, self.restarts - 1 - 2 * links)
        randoms = self.spread * torch.randn((extra, links), generator=gen, dtype=torch.float64)
        bends = torch.cat([torch.zeros(1, links, dtype=torch.float64), axes, -axes, randoms])[: self.restarts]
        return bends.to(start)[:, None].expand(-1, start.shape[0], -1).flatten(0, 1)

    @staticmethod
    def select(energy: torch.Tensor, contact: torch.Tensor) -> torch.Tensor:
        """``(B,)`` index of the best restart of each batch element, from ``energy`` and ``contact`` ``(R, B)``:
        the lowest energy without contact, or the lowest energy where every restart touches."""
        clear = energy.masked_fill(contact, float("inf"))
        return torch.where(contact.all(0), energy.argmin(0), clear.argmin(0))

    def descend(self, params: torch.Tensor, energy, progress=None, steps: range | None = None, moments=None):
        """Adam steps ``steps`` (default all ``iters``) on ``energy(params).sum()`` (each batch element's energy is
        its own), with a learning rate that decays linearly to zero over ``iters``, each followed by a projection
        into the joint limits; ``progress``, a tqdm bar, is advanced by one a step. ``moments`` (Adam's first
        and second, from the steps before) continue a descent; the new ones are returned. Adam is written out
        (``torch.optim.Adam``'s update with its default moments, the same numbers): the optimiser class imports
        ``torch._dynamo`` on first use, 1.4 s of a first plan."""
        (beta1, beta2), eps = ADAM_BETAS, ADAM_EPS
        first, second = (torch.zeros_like(params), torch.zeros_like(params)) if moments is None else moments
        for i in range(self.iters) if steps is None else steps:
            lr = self.lr * (1 - i / self.iters)  # decays to 0: a converged path
            # the gradient of the path alone: the body's own parameters (learnable lengths) get none
            (grad,) = torch.autograd.grad(energy(params).sum(), params)
            with torch.no_grad():
                first.mul_(beta1).add_(grad, alpha=1 - beta1)
                second.mul_(beta2).addcmul_(grad, grad, value=1 - beta2)
                denom = (second.sqrt() / (1 - beta2 ** (i + 1)) ** 0.5).add_(eps)
                params.addcdiv_(first, denom, value=-lr / (1 - beta1 ** (i + 1)))
                if self.limits is not None:
                    params.copy_(torch.maximum(torch.minimum(params, self.limits[1].to(params)), self.limits[0].to(params)))
            if progress is not None:
                progress.update()
        return first, second

    def rounds(self) -> list[tuple[range, int]]:
        """The path descent's ``(steps, restarts kept after them)``: halved after each fraction of
        :data:`PRUNE_AT` of ``iters`` (at least one kept), or one round of every restart without ``prune``."""
        if not self.prune:
            return [(range(self.iters), self.restarts)]
        ends = sorted({max(1, round(f * self.iters)) for f in PRUNE_AT if round(f * self.iters) < self.iters})
        out, begin, kept = [], 0, self.restarts
        for end in ends:
            kept = max(1, -(-kept // 2))  # the better half, rounded up
            out.append((range(begin, end), kept))
            begin = end
        return out + [(range(begin, self.iters), kept)]

    @staticmethod
    def keep_best(energy: torch.Tensor, contact: torch.Tensor, kept: int) -> torch.Tensor:
        """Rows of the ``kept`` restarts of each batch element to descend further, for ``energy`` and ``contact``
        ``(R, B)`` stored restart-major (row ``r · B + b``): the one :meth:`select` would choose now, then the
        lowest energies (a NaN last). ``(kept · B,)``, again restart-major. A path that crosses an obstacle early
        may lead by energy and leave it later, so contact ranks only the first."""
        restarts, batch = energy.shape
        finite = torch.nan_to_num(energy, nan=float("inf"))
        chosen = PosturePlanner.select(finite, contact)  # (B,)
        order = finite.scatter(0, chosen[None], float("-inf")).argsort(dim=0, stable=True)[:kept]  # (kept, B)
        return (order * batch + torch.arange(batch, device=energy.device)).flatten()

    def _descend_paths(self, start, target, obstacles, progress) -> tuple[torch.Tensor, ...]:
        """The two descents of :meth:`__call__`: the start ``(R · B, 1, L)`` and the rest of every kept restart's
        path ``(R · B, K, L)`` (``R`` the restarts kept, :meth:`rounds`), and the targets and obstacles repeated
        for them."""
        start, target, obstacles = (t.detach() for t in (start, target, obstacles))
        targets, obs = target.repeat(self.restarts, 1), obstacles.repeat(self.restarts, 1, 1)
        bends = self.bends(start)  # (R · B, L)
        # 1. the final posture alone (inverse kinematics with the obstacles and limits), from the start
        #    posture moved by each restart's bend, so that the restarts explore several final postures
        final = (start.repeat(self.restarts, 1) + bends).requires_grad_(True)
        self.descend(final, lambda th: self.energy(self.terms(th.unsqueeze(1), targets, obs)), progress)
        # 2. the whole path, from the straight line to that posture bent at its middle
        s = torch.linspace(0, 1, self.waypoints + 1, dtype=start.dtype, device=start.device)[:, None]
        fixed = start.repeat(self.restarts, 1).unsqueeze(1)
        free = fixed + s[1:] * (final.detach().unsqueeze(1) - fixed) + torch.sin(torch.pi * s[1:]) * bends.unsqueeze(1)
        free.requires_grad_(True)
        moments, batch = None, start.shape[0]
        for steps, kept in self.rounds():

            def energy(th, fixed=fixed, targets=targets, obs=obs):
                return self.energy(self.terms(torch.cat([fixed, th], 1), targets, obs))

            moments = self.descend(free, energy, progress, steps, moments)
            if kept < fixed.shape[0] // batch:
                with torch.no_grad():
                    terms = self.terms(torch.cat([fixed, free], 1), targets, obs)
                    rows = self.keep_best(self.energy(terms).view(-1, batch), (terms["clearance"] <= 0).view(-1, batch), kept)
                free = free.detach()[rows].requires_grad_(True)
                moments = tuple(m[rows] for m in moments)
                fixed, targets, obs = fixed[rows], targets[rows], obs[rows]
        return fixed, free, targets, obs

    @torch.enable_grad()
    def __call__(self, start: torch.Tensor, target: torch.Tensor, obstacles: torch.Tensor) -> PosturePlan:
        """Plan from ``start (B, L)`` to ``target (B, 2)`` around ``obstacles (B, O, 2)`` (model units, radians)."""
        links = len(self.ie.body)
        if start.dim() != 2 or start.shape[1] != links:
            raise ValueError(f"posture planner: start must be (B, {links}) angles, got {tuple(start.shape)}")
        if torch.is_inference_mode_enabled():
            raise RuntimeError("posture planner: it descends with autograd, so it cannot run under torch.inference_mode()")
        b = start.shape[0]
        if target.shape != (b, 2) or obstacles.dim() != 3 or obstacles.shape[0] != b or obstacles.shape[2] != 2:
            raise ValueError(
                f"posture planner: need target (B, 2) and obstacles (B, O, 2) for start (B, L) = {tuple(start.shape)}, "
                f"got {tuple(target.shape)} and {tuple(obstacles.shape)}"
            )
        if obstacles.shape[1] != len(self.radii):
            raise ValueError(f"posture planner: {obstacles.shape[1]} obstacles but {len(self.radii)} radii")
        what = (
            f"planning a path of postures ({b} scene{'s' if b > 1 else ''}, {self.restarts} restarts, {self.waypoints} waypoints)"
        )
        with phase(what), bar(desc="planning", total=2 * self.iters, unit="iter") as steps, _one_thread():
            fixed, free, targets, obs = self._descend_paths(start, target, obstacles, steps)
        with torch.no_grad():
            paths = torch.cat([fixed, free], 1)
            terms = self.terms(paths, targets, obs, samples=4 * self.samples)  # checked four times as finely
            energy = self.energy(terms).view(-1, b)
            contact = (terms["clearance"] <= 0).view(-1, b)
            best = self.select(energy, contact)
            pick = best * b + torch.arange(b, device=start.device)
            return PosturePlan(
                waypoints=paths[pick],
                clearance=terms["clearance"][pick],
                reach_error=terms["goal"][pick].sqrt(),
                energy=energy.flatten()[pick],
            )


@contextlib.contextmanager
def _one_thread():
    """Run the planner's descents on one intra-op thread, then restore the count: its tensors are small
    (some thousand postures), and on a 2-core machine two threads made it 2.5 times slower (11.1 s
    instead of 4.4 s for reach_avoid, idle), far more under load."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


class PosturePath(nn.Module):
    r"""Dynamics of an intrinsic unit that follow a path of postures (:class:`PosturePlanner`).

    With ``σ`` the arc length (in joint space) at the point of the path closest to the believed angles
    ``θ``, and ``g`` the path's point at ``min(σ + ℓ, S)`` (``S`` its length), a carrot ``ℓ = 2 s / k``
    ahead,

        f(θ) = k (g − θ) · min(1, s / (k |g − θ|)):

    the angles are pulled toward a point ahead of them on the path at speed at most ``s`` (radians per
    unit time), and come back onto it where they left it; over the last ``ℓ`` the carrot stops at the
    last posture, where ``f`` becomes a linear attractor of gain ``k``. The path and the carrot are taken
    as given (detached): the gradient of ``f`` reaches ``θ`` only through the pull ``k (g − θ)``.

    Args:
        waypoints: ``(B, K + 1, L)`` (or ``(K + 1, L)``, shared) postures of ``entity``; replace them with
            :meth:`set_path`.
        speed: ``s``; gain: ``k``.
    """

    def __init__(self, waypoints: torch.Tensor, speed: float, gain: float = 1.0, entity: int = 0):
        super().__init__()
        if speed <= 0 or gain <= 0:
            raise ValueError(f"posture path: speed and gain must be > 0, got {speed}, {gain}")
        if entity < 0:
            raise ValueError(f"posture path: entity must be an index >= 0, got {entity}")
        self.register_buffer("waypoints", torch.empty(0))
        self.set_path(waypoints)
        self.speed, self.gain, self.entity = speed, gain, entity

    def set_path(self, waypoints: torch.Tensor) -> None:
        """Follow ``waypoints (B, K + 1, L)`` or ``(K + 1, L)`` from now on."""
        w = torch.as_tensor(waypoints, dtype=torch.get_default_dtype()).detach()
        w = w.unsqueeze(0) if w.dim() == 2 else w
        if w.dim() != 3 or w.shape[1] < 2:
            raise ValueError(f"posture path: waypoints must be (B, K + 1, L) with K >= 1, got {tuple(w.shape)}")
        self.waypoints = w.to(self.waypoints.device) if self.waypoints.numel() else w

    def carrot(self, theta: torch.Tensor) -> torch.Tensor:
        """``g (B, L)`` for angles ``θ (B, L)``."""
        paths, _, links = self.waypoints.shape
        if paths not in (1, theta.shape[0]) or links != theta.shape[-1]:
            raise ValueError(
                f"posture path: waypoints hold {paths} paths of {links} angles, cannot follow {theta.shape[0]} agents of "
                f"{theta.shape[-1]} angles (plan again, or set_path, after changing the batch size)"
            )
        w = self.waypoints.to(theta).expand(theta.shape[0], -1, -1)
        a, b = w[:, :-1], w[:, 1:]  # (B, K, L)
        t, closest = closest_points_on_segments(a, b, theta.unsqueeze(1))
        seg = torch.argmin((closest - theta.unsqueeze(1)).square().sum(-1), dim=1, keepdim=True)  # (B, 1)
        lengths = (b - a).norm(dim=-1)  # (B, K)
        cum = torch.cat([torch.zeros_like(lengths[:, :1]), lengths.cumsum(1)], dim=1)  # (B, K + 1)
        here = cum.gather(1, seg) + t.squeeze(-1).gather(1, seg) * lengths.gather(1, seg)
        goal = torch.minimum(here + 2 * self.speed / self.gain, cum[:, -1:])
        j = (torch.searchsorted(cum, goal, right=True) - 1).clamp(0, lengths.shape[1] - 1)  # the goal's segment
        frac = ((goal - cum.gather(1, j)) / lengths.gather(1, j).clamp_min(1e-12)).clamp(0, 1)
        pick = j.unsqueeze(-1).expand(-1, 1, theta.shape[-1])
        return (a.gather(1, pick) + frac.unsqueeze(-1) * (b - a).gather(1, pick)).squeeze(1)

    def forward(self, x: torch.Tensor, v=None) -> torch.Tensor:
        if self.entity >= x.shape[1]:
            raise ValueError(f"posture path: entity {self.entity} is not one of the {x.shape[1]} entities of the unit")
        theta = x[:, self.entity]  # (B, L)
        pull = self.gain * (self.carrot(theta.detach()) - theta)
        pull = pull * (self.speed / pull.norm(dim=-1, keepdim=True).clamp_min(self.speed))
        out = torch.zeros_like(x)
        return torch.cat([out[:, : self.entity], pull.unsqueeze(1), out[:, self.entity + 1 :]], dim=1)
