"""Intrinsic–extrinsic (IE) modules for a whole body at once (``eq:kin_lkh``).

Each link ``j`` has an intrinsic belief (its joint angle) and an extrinsic belief
``x_e = [p_x, p_y, cos φ, sin φ]`` (end position and absolute orientation). The extrinsic likelihood

    x_e⁽ʲ⁾ = T(θ_j, l_j)ᵀ x_e⁽ᵖᵃʳᵉⁿᵗ⁽ʲ⁾⁾ + w

is linear in the parent's frame, so its gradients are the paper's ``Tᵀ ε`` (to the parent) and
``∂T ⊙ [ε x_eᵀ]`` (to the angle). All links, and all entities (self, objects, other agents), are
computed in one batched op: parents' frames are gathered by index, then every roto-translation is
applied at once.

The transformation can also be learned in full: with ``learnable_weights`` each link holds three
``4 × 4`` weight matrices and ``T(θ)ᵀ = W₀ + cos θ W_c + sin θ W_s``, a general linear map of the parent
frame whose entries depend on the angle through ``cos θ`` and ``sin θ``. The roto-translation is the
special case the weights start from; learned weights can also absorb what a length cannot, such as a
joint's angular offset (``R(θ + δ)`` is linear in ``cos θ``, ``sin θ``) or a bent link. The extrinsic unit's prior *is* this prediction, so ``ε_o⁽ⁱ⁾ = ε_η⁽ⁱ⁺¹⁾``
(the observation of a level is the prior of the level below, ``fig:hierarchies_new``).

:class:`IELink` is that prior, ``eq:kin_lkh`` computed from both units' beliefs (and, at a second order,
the motion of the frames it implies), and :func:`ie_units` builds a body's pair of units linked by it:
the intrinsic unit of the angles and the extrinsic unit of the frames.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

from ..core._jvp import has_closed_form, jvp
from ..core.precision import Precision
from ..core.unit import Prior, Unit
from ..kinematics.tree import BodySpec
from .tools import rototranslate

__all__ = ["PlanarIE", "EXTRINSIC_DIM", "IELink", "ie_units", "angle_features", "rototranslation_weights"]

EXTRINSIC_DIM = 4  #: [p_x, p_y, cos φ, sin φ]


class PlanarIE(nn.Module):
    """The planar roto-translations of a body, for every link and entity.

    Args:
        body: the tree (parents, lengths).
        base: ``(x, y, orientation_deg)`` of the base frame ``x_e⁽⁰⁾``.
        learnable_lengths: make the link lengths a parameter (log-parameterised, so they stay > 0).
        learnable_weights: learn the full transformation ``(L, 3, 4, 4)`` weights ``[W₀, W_c, W_s]``
            instead, initialised at the roto-translation of ``body``'s lengths.

    Raises:
        ValueError: both ``learnable_lengths`` and ``learnable_weights`` (the weights contain the lengths).
    """

    def __init__(
        self,
        body: BodySpec,
        base: Sequence[float] = (0.0, 0.0, 0.0),
        learnable_lengths: bool = False,
        learnable_weights: bool = False,
    ):
        super().__init__()
        if learnable_lengths and learnable_weights:
            raise ValueError(
                "PlanarIE: learnable_lengths and learnable_weights exclude each other (the weights hold the lengths)"
            )
        self.body = body
        self.register_buffer("parent_index", torch.tensor(body.parents) + 1)  # 0 = the base frame
        log_lengths = torch.tensor(body.lengths).log()
        if learnable_lengths:
            self.log_lengths = nn.Parameter(log_lengths)
        else:
            self.register_buffer("log_lengths", log_lengths)
        self.weights = nn.Parameter(rototranslation_weights(log_lengths.exp())) if learnable_weights else None
        phi = math.radians(base[2])
        self.register_buffer("base", torch.tensor([base[0], base[1], math.cos(phi), math.sin(phi)]))

    @property
    def lengths(self) -> torch.Tensor:
        """The link lengths of the roto-translations (with learned weights: the lengths they started from)."""
        return self.log_lengths.exp()

    def parent_frames(self, x_e: torch.Tensor) -> torch.Tensor:
        """``x_e⁽ᵖᵃʳᵉⁿᵗ⁽ʲ⁾⁾`` for every link: ``(B, E, L, 4)`` → ``(B, E, L, 4)`` (the base for roots)."""
        base = self.base.to(x_e).expand(*x_e.shape[:-2], 1, EXTRINSIC_DIM)
        return torch.cat([base, x_e], dim=-2).index_select(-2, self.parent_index)

    def matrices(self, angles: torch.Tensor) -> torch.Tensor:
        """``T(θ, l)``: ``(…, L)`` → ``(…, L, 4, 4)``, so that ``x_e = Tᵀ x_parent``."""
        if self.weights is not None:
            return torch.einsum("...lk,lkij->...lji", angle_features(angles), self.weights.to(angles))
        c, s, ln = torch.cos(angles), torch.sin(angles), self.lengths.to(angles).expand_as(angles)
        zero, one = torch.zeros_like(c), torch.ones_like(c)
        rows = [
            [one, zero, ln * c, -ln * s],
            [zero, one, ln * s, ln * c],
            [zero, zero, c, -s],
            [zero, zero, s, c],
        ]
        transposed = torch.stack([torch.stack(r, dim=-1) for r in rows], dim=-2)  # Tᵀ
        return transposed.transpose(-1, -2)

    def transform(self, angles: torch.Tensor, parents: torch.Tensor) -> torch.Tensor:
        """``T(θ, l)ᵀ x_parent`` for every link, without building the matrices: ``(…, L)``, ``(…, L, 4)`` → ``(…, L, 4)``."""
        if self.weights is not None:
            return torch.einsum("...lk,lkij,...lj->...li", angle_features(angles), self.weights.to(angles), parents)
        return rototranslate(angles, self.lengths.to(angles), parents)

    def forward(self, angles: torch.Tensor, x_e: torch.Tensor) -> torch.Tensor:
        """The extrinsic prediction of every link from the intrinsic angles and the parents' extrinsic beliefs.

        Args:
            angles: ``(B, E, L)``; x_e: ``(B, E, L, 4)``.

        Returns:
            ``(B, E, L, 4)``.
        """
        return self.transform(angles, self.parent_frames(x_e))

    def jvp(self, primals: tuple[torch.Tensor, torch.Tensor], tangents: tuple[torch.Tensor, torch.Tensor]):
        """``(forward(angles, x_e), its derivative along (angles', x_e'))``, in closed form (what
        ``torch.func.jvp(self, primals, tangents)`` computes, a few times faster; the parameters are constants).

        The parents' motion is gathered like their frames (the base does not move); the roto-translation's
        derivative is :func:`~pcaif.hierarchy.tools.rototranslate_jvp`, and with learned weights
        ``d/dt T(θ)ᵀ x = T(θ)ᵀ x' + θ' (−sin θ W_c + cos θ W_s) x``.

        Args:
            primals: ``(angles (B, E, L), x_e (B, E, L, 4))``; tangents: their motion, the same shapes.

        Returns:
            ``(prediction, motion)``, both ``(B, E, L, 4)``.
        """
        (angles, x_e), (d_angles, d_x_e) = primals, tangents
        if self.weights is None:
            return self.path_jvp(torch.stack([angles, d_angles]), torch.stack([x_e, d_x_e])).unbind(0)
        parents, d_parents = self._parents_path(torch.stack([x_e, d_x_e])).unbind(0)
        weights = self.weights.to(angles)
        features = angle_features(angles)
        d_features = torch.stack([torch.zeros_like(angles), -features[..., 2], features[..., 1]], dim=-1) * d_angles[..., None]
        motion = torch.einsum("...lk,lkij,...lj->...li", features, weights, d_parents) + torch.einsum(
            "...lk,lkij,...lj->...li", d_features, weights, parents
        )
        return self.transform(angles, parents), motion

    def path_jvp(self, angles: torch.Tensor, x_e: torch.Tensor) -> torch.Tensor:
        """:meth:`jvp` with each primal and its tangent stacked on a leading axis, as paths of two orders:
        ``angles (2, …, L)``, ``x_e (2, …, L, 4)`` → ``[forward(angles[0], x_e[0]), its motion]`` ``(2, …, L, 4)``.

        The form :class:`IELink` takes, one op a step for both orders (:func:`_rototranslate_path`). Like :meth:`jvp`
        it is not inherited: a subclass that changes ``forward`` declares it again after checking that it holds.
        """
        if self.weights is not None:
            return torch.stack(self.jvp((angles[0], x_e[0]), (angles[1], x_e[1])))
        return _rototranslate_path(angles, self.lengths.to(angles), self._parents_path(x_e))

    def _parents_path(self, x_e: torch.Tensor) -> torch.Tensor:
        """The parents' frames and their motion ``(2, …, L, 4)`` of ``x_e (2, …, L, 4)``; the base frame does not move."""
        base = torch.stack([self.base, torch.zeros_like(self.base)]).to(x_e)
        base = base.view(2, *(1,) * (x_e.dim() - 2), EXTRINSIC_DIM).expand(*x_e.shape[:-2], 1, EXTRINSIC_DIM)
        return torch.cat([base, x_e], dim=-2).index_select(-2, self.parent_index)

    def chain_from_angles(self, angles: torch.Tensor) -> torch.Tensor:
        """Consistent extrinsic states for given angles (forward kinematics by repeated transforms): ``(…, L, 4)``."""
        x_e = self.base.to(angles).expand(*angles.shape, EXTRINSIC_DIM).clone()
        for _ in range(self.body.depth):  # each pass fixes one more level; used for initial beliefs only
            x_e = self.transform(angles, self.parent_frames(x_e))
        return x_e


def angle_features(angles: torch.Tensor) -> torch.Tensor:
    """``[1, cos θ, sin θ]``: ``(…, L)`` → ``(…, L, 3)``."""
    return torch.stack([torch.ones_like(angles), torch.cos(angles), torch.sin(angles)], dim=-1)


def _rototranslate_path(angles: torch.Tensor, lengths: torch.Tensor, parents: torch.Tensor) -> torch.Tensor:
    """:func:`~pcaif.hierarchy.tools.rototranslate_jvp` with constant lengths, on paths of two orders: ``angles
    (2, …, L)`` (``[θ, θ']``) and the parents' frames ``parents (2, …, L, 4)`` (``[x_parent, x_parent']``) →
    ``[T(θ, l)ᵀ x_parent, its derivative]`` ``(2, …, L, 4)``.

    With ``J`` the turn by 90° (``J R(θ) = R(θ) J``), ``o = R(θ) o_parent`` and ``o' = R(θ) (o_parent' + θ' J o_parent)``:
    ``R(θ)`` applied once to the stacked ``[o_parent, o_parent' + θ' J o_parent]``, then ``[p + l o, o]`` and
    ``[p' + l o', o']`` in one op each.
    """
    theta, d_theta = angles.unbind(0)
    positions, orientations = parents[..., :2], parents[..., 2:]
    sign = orientations.new_tensor([-1.0, 1.0])  # J (x, y) = (−y, x) = flip(x, y) · (−1, 1)
    o_parent, d_o_parent = orientations.unbind(0)
    turned = torch.stack([o_parent, d_o_parent + d_theta[..., None] * (o_parent.flip(-1) * sign)])
    rotated = torch.cos(theta)[..., None] * turned + torch.sin(theta)[..., None] * (turned.flip(-1) * sign)  # R(θ)
    return torch.cat([positions + lengths[..., None] * rotated, rotated], dim=-1)


def rototranslation_weights(lengths: torch.Tensor) -> torch.Tensor:
    """The weights ``[W₀, W_c, W_s]`` ``(L, 3, 4, 4)`` of the planar roto-translations of links of ``lengths``.

    ``Tᵀ = W₀ + cos θ W_c + sin θ W_s`` maps a parent frame ``[p, cos φ, sin φ]`` to
    ``[p + l (cos(φ + θ), sin(φ + θ)), cos(φ + θ), sin(φ + θ)]``.
    """
    eye = torch.eye(2, dtype=lengths.dtype, device=lengths.device)
    quarter = torch.tensor([[0.0, -1.0], [1.0, 0.0]], dtype=lengths.dtype, device=lengths.device)  # rotation by 90°
    w = torch.zeros(lengths.shape[0], 3, EXTRINSIC_DIM, EXTRINSIC_DIM, dtype=lengths.dtype, device=lengths.device)
    w[:, 0, :2, :2] = eye  # the parent's position passes through
    for k, rot in ((1, eye), (2, quarter)):  # R(θ) = cos θ I + sin θ J rotates the parent's orientation …
        w[:, k, 2:, 2:] = rot
        w[:, k, :2, 2:] = lengths[:, None, None] * rot  # … and the position moves by l times the new orientation
    return w


class IELink(nn.Module):
    """The extrinsic unit's prior: ``ηₓ,e = T(μ_i)ᵀ μ_e[parents]``, computed from both units' beliefs.

    With ``orders = 2`` the link also predicts the motion of the frames from the motion of the angles
    and of the parents (the directional derivative along ``(μ_i', μ_e')``, :meth:`PlanarIE.jvp`), so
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
        if has_closed_form(self.ie, "path_jvp"):  # PlanarIE.path_jvp: the orders stay stacked
            return self.ie.path_jvp(mu_i[:, :2].movedim(1, 0), mu_e[:, :2].movedim(1, 0)).movedim(0, 1)  # (B, 2, E, L, 4)
        (angles, d_angles), (frames, d_frames) = mu_i[:, :2].unbind(1), mu_e[:, :2].unbind(1)
        pred, motion = jvp(self.ie, (angles, frames), (d_angles, d_frames))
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
