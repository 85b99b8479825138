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
obstacle between two checked postures. It works in stages, every step projected into the joint limits:

1. the final posture of every restart alone (inverse kinematics with the obstacles and limits), by
   Levenberg–Marquardt on the residuals whose squares make the energy (:meth:`PosturePlanner.solve_posture`);
2. every restart's whole path in ``K / coarse`` steps, by Adam (:meth:`PosturePlanner.descend`: each path
   with its own rate, halved ``halvings`` times, each after ``patience`` steps without a relative
   improvement of ``tolerance``; the work of a step is that of the paths still moving);
3. the ``keep`` best paths of each element: their final postures solved again from where the paths end,
   their inner postures interpolated to ``K`` steps and polished between the fixed ends with a rate that
   decays to zero.

The path is then checked four times as finely, and the best of each batch element is the one without
contact, then with the smallest energy.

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
        iters, lr: the most Adam steps of stage 2 (stage 3 takes ``iters // 3``, each Levenberg–Marquardt solve
            ``iters // 10``) and Adam's initial rate (radians; stage 3 starts at ``lr / 4``).
        spread: size of the restarts' bends (radians).
        goal_weight, obstacle_weight, margin_weight, step_weight: ``w_g``, ``w_o``, ``w_m``, ``w_s``: a
            contact or a long step costs more than a missed target, which costs more than a narrow pass.
            A weak step penalty lets the contact term split a path that crosses an obstacle and stretch
            the step between the halves over it.
        seed: of the bends.
        patience, tolerance, halvings: the stopping rule of each path's descent (:meth:`descend`): its rate
            is halved after ``patience`` steps without a relative improvement of ``tolerance``, and it
            stops after ``halvings`` halvings (at ``lr / 2^halvings``).
        coarse, keep: stage 2 plans in ``waypoints // coarse`` steps; stage 3 polishes the ``keep`` best
            paths of each element.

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
        patience: int = 5,
        tolerance: float = 3e-3,
        halvings: int = 5,
        coarse: int = 4,
        keep: int = 2,
    ):
        links = len(ie.body)
        if not -links <= link < links:
            raise ValueError(f"posture planner: link {link} is not a link of this {links}-link body")
        counts = (("waypoints", waypoints), ("samples", samples), ("restarts", restarts), ("iters", iters))
        for name, value in (*counts, ("patience", patience), ("halvings", halvings), ("coarse", coarse), ("keep", keep)):
            if value < 1:
                raise ValueError(f"posture planner: {name} must be >= 1, got {value}")
        if max_step <= 0:
            raise ValueError(f"posture planner: max_step must be > 0, got {max_step}")
        if not 0 <= tolerance < 1:
            raise ValueError(f"posture planner: tolerance must be in [0, 1), got {tolerance}")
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
        self.seed = seed
        self.patience, self.tolerance, self.halvings = patience, tolerance, halvings
        self.coarse, self.keep = coarse, min(keep, restarts)

    def dense(self, path: torch.Tensor, samples: int) -> torch.Tensor:
        """``(N, K + 1, L)`` → ``(N, K · samples + 1, L)``: the postures checked for contact."""
        s = torch.arange(samples, dtype=path.dtype, device=path.device) / samples
        steps = path[:, :-1, None] + s[:, None] * (path[:, 1:, None] - path[:, :-1, None])  # (N, K, S, L)
        return torch.cat([steps.flatten(1, 2), path[:, -1:]], dim=1)

    def terms(
        self,
        path: torch.Tensor,
        target: torch.Tensor,
        obstacles: torch.Tensor,
        samples: int | None = None,
        max_step: float | None = None,
    ) -> dict[str, torch.Tensor]:
        """The energy's terms ``(N,)`` of paths ``(N, K + 1, L)`` for targets ``(N, 2)`` and obstacles ``(N, O, 2)``,
        the obstacles checked at ``samples`` postures a step and steps longer than ``max_step`` penalised
        (defaults: the planner's)."""
        n, points, links = path.shape
        end = self.segments(path[:, -1])[1][:, self.link]
        dense = self.dense(path, samples or self.samples)
        steps = (path[:, 1:] - path[:, :-1]).norm(dim=-1)  # (N, K)
        clearance = self.clearance(dense, obstacles)  # (N, P, L, O)
        return {
            "goal": (end - target).square().sum(-1),
            "action": (points - 1) * steps.square().sum(-1),
            "long_steps": torch.relu(steps - (max_step or self.max_step)).square().sum(-1),
            "contact": torch.relu(-clearance).square().sum((1, 2, 3)),
            "narrow": torch.relu(self.margin - clearance).square().sum((1, 2, 3)),
            "clearance": clearance.amin((1, 2, 3)),
        }

    def clearance(self, postures: torch.Tensor, obstacles: torch.Tensor) -> torch.Tensor:
        """``(N, P, L, O)``: distance from each link of ``postures (N, P, L)`` (the segment from its parent's
        end, or the base, to its end) to the edge of each obstacle ``(N, O, 2)``; negative inside it."""
        starts, ends = self.segments(postures)  # (N, P, L, 2) each
        point = obstacles[:, None, None]  # (N, 1, 1, O, 2)
        _, closest = closest_points_on_segments(starts.unsqueeze(-2), ends.unsqueeze(-2), point)  # (N, P, L, O, 2)
        dist = (closest - point).square().sum(-1).clamp_min(1e-12).sqrt()  # a norm with a gradient at 0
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

    def descend(self, params: torch.Tensor, energy, progress=None, polish: bool = False) -> None:
        """Adam on every row of ``params (N, …)`` in place, each row with its own learning rate and its own stop.

        ``energy(theta, rows)`` gives the ``(n,)`` energies of the rows ``rows`` (indices) at ``theta (n, …)``; a
        row's gradient is its own energy's. Each step is followed by a projection into the joint limits. A
        row's rate starts at ``lr`` and is halved when its energy has not fallen below ``(1 − tolerance)`` times
        its best for ``patience`` steps; after ``halvings`` halvings the row has converged and drops out of the
        computation (the steps of the others cost only their rows). At most ``iters`` steps. With ``polish``,
        instead, ``iters // 3`` steps from ``lr / 4`` decaying linearly to zero (a refinement of a converged
        path that ends converged). ``progress``, a tqdm bar, is advanced by one a step.
        """
        iters, rate = (self.iters // 3 or 1, self.lr / 4) if polish else (self.iters, self.lr)
        n, view = params.shape[0], (-1,) + (1,) * (params.dim() - 1)
        (beta1, beta2), eps = ADAM_BETAS, ADAM_EPS
        first, second = torch.zeros_like(params), torch.zeros_like(params)
        lr = torch.full((n,), rate, dtype=params.dtype, device=params.device)
        best = torch.full_like(lr, float("inf"))
        stalled = torch.zeros(n, dtype=torch.long, device=params.device)
        halved = torch.zeros_like(stalled)
        rows = torch.arange(n, device=params.device)
        for i in range(iters):
            if polish:
                lr.fill_(rate * (1 - i / iters))
            theta = params.detach()[rows].requires_grad_(True)
            e = energy(theta, rows)
            # the gradient of the path alone: the body's own parameters (learnable lengths) get none
            (grad,) = torch.autograd.grad(e.sum(), theta)
            m = first[rows] = beta1 * first[rows] + (1 - beta1) * grad
            v = second[rows] = beta2 * second[rows] + (1 - beta2) * grad.square()
            step = (m / (1 - beta1 ** (i + 1))) / ((v / (1 - beta2 ** (i + 1))).sqrt() + eps)
            new = theta.detach() - lr[rows].view(view) * step
            new = self._project(new)
            with torch.no_grad():
                params[rows] = new
            e = e.detach()
            improved = e < best[rows] - self.tolerance * best[rows].abs()
            best[rows] = torch.minimum(best[rows], e)
            stalled[rows] = torch.where(improved, 0, stalled[rows] + 1)
            plateau = rows[stalled[rows] >= self.patience]
            lr[plateau], stalled[plateau], halved[plateau] = 0.5 * lr[plateau], 0, halved[plateau] + 1
            if progress is not None:
                progress.update()
            rows = rows if polish else rows[halved[rows] < self.halvings]
            if len(rows) == 0:
                break

    def residuals(self, posture: torch.Tensor, target: torch.Tensor, obstacles: torch.Tensor) -> torch.Tensor:
        """``(N, 2 + 2 L O)``: the residuals of one posture ``(N, L)`` whose squares sum to its energy (a path of
        no steps): ``√w_g (p_link − v)``, ``√w_o max(0, −d)`` and ``√w_m max(0, m − d)`` for every link and obstacle."""
        w_goal, w_obstacle, w_margin, _ = self.weights
        end = self.segments(posture)[1][:, self.link]  # (N, 2)
        clearance = self.clearance(posture.unsqueeze(1), obstacles).flatten(1)  # (N, L · O)
        parts = [w_goal**0.5 * (end - target), w_obstacle**0.5 * torch.relu(-clearance)]
        return torch.cat(parts + [w_margin**0.5 * torch.relu(self.margin - clearance)], dim=1)

    def solve_posture(self, posture: torch.Tensor, target: torch.Tensor, obstacles: torch.Tensor, progress=None) -> torch.Tensor:
        """The final postures ``(N, L)``: Levenberg–Marquardt on :meth:`residuals` from ``posture (N, L)``, each row
        with its own damping, each step projected into the joint limits and kept only where it lowers the
        energy. The Jacobian ``(N, R, L)`` of each row's ``R`` residuals takes one backward pass, batched over
        them. A row stops when a kept step lowers its energy by less than a relative ``tolerance²`` or its
        damping passes ``1e8`` (no step lowers it); all stop after ``iters // 10`` steps (a row still moving then
        slides along a limit or an obstacle: the path's descents move its final posture further)."""
        posture = posture.detach().clone()
        damping = torch.full(posture.shape[:1], 1e-3, dtype=posture.dtype, device=posture.device)
        rows = torch.arange(posture.shape[0], device=posture.device)
        for _ in range(self.iters // 10 or 1):
            theta, goal, obs = posture[rows].requires_grad_(True), target[rows], obstacles[rows]
            res = self.residuals(theta, goal, obs)  # (n, R)
            count = res.shape[1]  # one backward pass a residual (each row's are its own)
            jac = torch.stack(
                [torch.autograd.grad(res[:, i].sum(), theta, retain_graph=i + 1 < count)[0] for i in range(count)], 1
            )
            res = res.detach()  # jac: (n, R, L)
            normal, lam = jac.mT @ jac, damping[rows, None, None]  # (n, L, L)
            scaled = torch.diag_embed(normal.diagonal(dim1=1, dim2=2).clamp_min(1e-12))
            step = torch.linalg.solve(normal + lam * scaled, -(jac.mT @ res.unsqueeze(-1))).squeeze(-1)
            trial = self._project(theta.detach() + step)
            with torch.no_grad():
                before, after = res.square().sum(1), self.residuals(trial, goal, obs).square().sum(1)
            better = after < before
            posture[rows] = torch.where(better[:, None], trial, theta.detach())
            damping[rows] = torch.where(better, damping[rows] / 3, damping[rows] * 2)
            if progress is not None:
                progress.update()
            going = torch.where(better, after < (1 - self.tolerance**2) * before, damping[rows] < 1e8)
            rows = rows[going]
            if len(rows) == 0:
                break
        return posture

    def _project(self, posture: torch.Tensor) -> torch.Tensor:
        """``posture`` clamped into the joint limits (if any)."""
        if self.limits is None:
            return posture
        return torch.maximum(torch.minimum(posture, self.limits[1].to(posture)), self.limits[0].to(posture))

    def _descend_paths(self, start, target, obstacles, progress) -> tuple[torch.Tensor, ...]:
        """The stages of :meth:`__call__`: returns the paths ``(k · B, K + 1, L)`` of the ``k = keep`` best
        restarts of every element, and their targets and obstacles."""
        start, target, obstacles = (t.detach() for t in (start, target, obstacles))
        r, b = self.restarts, start.shape[0]
        targets, obs = target.repeat(r, 1), obstacles.repeat(r, 1, 1)
        bends = self.bends(start)  # (R · B, L)
        # 1. the final posture alone (inverse kinematics with the obstacles and limits), from the start
        #    posture moved by each restart's bend, so that the restarts explore several final postures
        first = start.repeat(r, 1).unsqueeze(1)  # (R · B, 1, L)
        last = self.solve_posture(first[:, 0] + bends, targets, obs, progress).unsqueeze(1)
        # 2. every restart's path in coarse steps, from the straight line to that posture bent at its middle
        steps = max(1, self.waypoints // self.coarse)
        s = torch.linspace(0, 1, steps + 1, dtype=start.dtype, device=start.device)[1:, None]
        free = first + s * (last - first) + torch.sin(torch.pi * s) * bends.unsqueeze(1)  # (R · B, K_c, L)
        self._descend_path(first, free, None, targets, obs, progress)
        # 3. the best restarts of each element: their final postures solved again from where the paths end,
        #    then the inner postures, interpolated to the path's own steps, polished between fixed ends
        with torch.no_grad():  # contacts cost w_o in the energy: the lowest are the clear ones
            path = torch.cat([first, free], 1)
            energy = self.energy(self.terms(path, targets, obs, max_step=self.max_step * self.waypoints / steps))
        kept = energy.view(r, b).argsort(dim=0)[: self.keep]  # (k, B)
        rows = (kept * b + torch.arange(b, device=start.device)).flatten()  # (k · B,)
        first, targets, obs = first[rows], targets[rows], obs[rows]
        last = self.solve_posture(free[rows, -1], targets, obs, progress).unsqueeze(1)
        path = torch.cat([path[rows, :-1], last], 1).transpose(1, 2)  # (k · B, L, K_c + 1)
        path = nn.functional.interpolate(path, size=self.waypoints + 1, mode="linear", align_corners=True).transpose(1, 2)
        inner = path[:, 1:-1].contiguous()
        self._descend_path(first, inner, last, targets, obs, progress, polish=True)
        return torch.cat([first, inner, last], 1), targets, obs

    def _descend_path(self, first, free, last, targets, obs, progress, polish: bool = False) -> None:
        """Descend the postures ``free (N, K', L)`` of the paths ``[first, free]`` (``last`` ``None``) or
        ``[first, free, last]`` in place, in their steps: a coarse path has ``max_step`` scaled by ``K`` over its
        steps, so that a step bounds the same stretch of joint space."""
        if free.shape[1] == 0:
            return
        max_step = self.max_step * self.waypoints / (free.shape[1] + (last is not None))

        def energy(th, rows):
            path = torch.cat([first[rows], th] + ([] if last is None else [last[rows]]), 1)
            return self.energy(self.terms(path, targets[rows], obs[rows], max_step=max_step))

        self.descend(free, energy, progress, polish)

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
        total = 2 * (self.iters // 10 or 1) + self.iters + (self.iters // 3 or 1)
        with phase(what), bar(desc="planning", total=total, unit="iter") as steps, _one_thread():
            paths, targets, obs = self._descend_paths(start, target, obstacles, steps)
        with torch.no_grad():
            terms = self.terms(paths, targets, obs, samples=4 * self.samples)  # checked four times as finely
            energy = self.energy(terms).view(self.keep, b)
            contact = (terms["clearance"] <= 0).view(self.keep, b)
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
    (some thousand postures), and on a 2-core machine two threads made the old planner 2.5 times slower
    (11.1 s instead of 4.4 s for reach_avoid, idle), more under load."""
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
