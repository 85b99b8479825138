r"""Tools as virtual levels of the body (``fig:hhm``, section "Flexible hierarchies" of the paper).

A tool with its own kinematic structure (a stick: two positions and an angle) joins the body's IE hierarchy as one more
IE level below a link of the body, the hand. Its intrinsic belief holds the tool's angle relative to the hand and its
length, ``x_t = [θ, l]`` (the intrinsic units of an IE module "also encode information about limb lengths"), and its
extrinsic belief the frame of the tool's far end, linked to the hand's frame by the roto-translation of every link
(``eq:kin_lkh``), with the length a belief instead of a constant:

.. math:: x_v = T(θ, l)ᵀ x_e⁽ʰᵃⁿᵈ⁾ = [p + l (\cos(φ + θ), \sin(φ + θ)), \cos(φ + θ), \sin(φ + θ)].

The level exists in the model and not in the plant: no proprioception reaches it, and it is built only for the
entities (parallel pathways of the body's IE units, ``fig:others_body``) that hold a tool in the agent's mind, e.g. the
arm with the tool held (the tool's near end seen at its hand, its far end at the virtual level) and the arm-plus-tool
chain whose virtual tip is seen at a ball. The real arm (the self) has none. The length is inferred from vision while
the agent acts: its gradient is the IE error of the virtual level along the tool, ``∂F/∂l = −(Π ε_v)[:2] · u``, ``u`` the
tool's direction.

* :func:`rototranslate`: the planar ``T(θ, l)ᵀ x`` with a length per entry (a pure function; :class:`PlanarIE` uses it).
* :class:`VirtualLink`: the virtual extrinsic unit's prior, from the body's hand frames and the tool's beliefs.
* :func:`virtual_units`: the tool's intrinsic unit ``(E_v, 2)`` and extrinsic unit ``(E_v, 4)``.
* :class:`Follow`: dynamics that pull some entries of a state toward others (one pathway copies another's tool, or
  its hand's orientation).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import torch
from torch import nn
from torch.func import jvp

from ..core.precision import Precision
from ..core.unit import Prior, Unit

__all__ = [
    "ANGLE",
    "LENGTH",
    "Follow",
    "OrientationNorm",
    "VirtualLink",
    "rototranslate",
    "rototranslate_jvp",
    "virtual_units",
]

ANGLE, LENGTH = 0, 1  #: the entries of a tool's intrinsic state ``[θ, l]``


def rototranslate(angles: torch.Tensor, lengths: torch.Tensor, parents: torch.Tensor) -> torch.Tensor:
    """``T(θ, l)ᵀ x_parent`` of planar links: ``(…)``, ``(…)``, ``(…, 4)`` → ``(…, 4)`` (``eq:kin_lkh``).

    The parent frame ``[p, cos φ, sin φ]`` is rotated by ``θ`` and moved by ``l`` along its new orientation:
    ``[p + l (cos(φ + θ), sin(φ + θ)), cos(φ + θ), sin(φ + θ)]``, written with the parent's ``cos φ``, ``sin φ``
    (so it is linear in the parent frame, and its gradients are the paper's ``Tᵀ ε``).
    """
    c, s = torch.cos(angles), torch.sin(angles)
    pc, ps = parents[..., 2], parents[..., 3]
    oc, os_ = c * pc - s * ps, s * pc + c * ps  # rotated orientation
    return torch.stack([parents[..., 0] + lengths * oc, parents[..., 1] + lengths * os_, oc, os_], dim=-1)


def rototranslate_jvp(
    angles: torch.Tensor,
    lengths: torch.Tensor,
    parents: torch.Tensor,
    d_angles: torch.Tensor,
    d_lengths: torch.Tensor | None,
    d_parents: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`rototranslate` and its derivative along ``(θ', l', x_parent')`` (``None`` for constant lengths).

    With ``o = R(θ) o_parent`` and ``u = (−o_y, o_x)`` (``o`` turned by 90°), the frame ``[p + l o, o]`` moves at
    ``[p' + l' o + l o', o']``, ``o' = R(θ) o_parent' + θ' u``: the closed form of what ``torch.func.jvp`` computes,
    in a few elementwise ops (forward-mode AD of this product with a constant ``l`` is several times slower).

    Returns:
        ``(T(θ, l)ᵀ x_parent, its derivative)``, both ``(…, 4)``.
    """
    c, s = torch.cos(angles), torch.sin(angles)
    (px, py, pc, ps), (dpx, dpy, dpc, dps) = parents.unbind(-1), d_parents.unbind(-1)  # one op each, not four
    oc, os_ = c * pc - s * ps, s * pc + c * ps  # rotated orientation
    doc, dos = c * dpc - s * dps - d_angles * os_, s * dpc + c * dps + d_angles * oc  # its motion
    dx, dy = dpx + lengths * doc, dpy + lengths * dos
    if d_lengths is not None:
        dx, dy = dx + d_lengths * oc, dy + d_lengths * os_
    frame = torch.stack([px + lengths * oc, py + lengths * os_, oc, os_], dim=-1)
    return frame, torch.stack([dx, dy, doc, dos], dim=-1)


class VirtualLink(nn.Module):
    """The prior of a virtual level's frames: ``η_v[k] = T(θ_k, l_k)ᵀ μ_e[entities[k], parent]`` (module docstring).

    Args:
        body: the body's extrinsic unit (frames ``(E, L, 4)``).
        intrinsic, extrinsic: the tool's units, ``[θ, l]`` ``(E_v, 2)`` and frames ``(E_v, 4)``.
        parent: the body's link whose end holds the tool (the hand).
        entities: the body's entity of each of the tool's ``E_v`` entities.
        orders: 1 links the frames (``eq:kin_lkh``); 2 also their motion, from the motion of the hand's frame and of
            ``[θ, l]`` (the directional derivative, as :class:`~pcaif.hierarchy.IELink`).
    """

    def __init__(self, body: str, intrinsic: str, extrinsic: str, *, parent: int, entities: Sequence[int], orders: int = 1):
        super().__init__()
        if orders not in (1, 2):
            raise ValueError(f"virtual link: orders must be 1 or 2, got {orders}")
        if not entities:
            raise ValueError("virtual link: give at least one entity")
        self.body, self.intrinsic, self.extrinsic = body, intrinsic, extrinsic
        self.parent, self.orders = parent, orders
        self.register_buffer("entities", torch.tensor(list(entities)))
        self.register_buffer("parent_index", torch.tensor([parent]))
        self.register_buffer("tool_entries", torch.tensor([ANGLE, LENGTH]))

    def predict(self, tool: torch.Tensor, frames: torch.Tensor) -> torch.Tensor:
        """``(B, E_v, 2)`` tool states and the body's frames ``(B, E, L, 4)`` → the virtual frames ``(B, E_v, 4)``."""
        # index_select (a copy), not a view: forward-mode AD under torch.compile wants the tangent's layout to match
        parents = frames.index_select(1, self.entities).index_select(2, self.parent_index).squeeze(2)  # (B, E_v, 4)
        angle, length = tool.index_select(-1, self.tool_entries).unbind(-1)  # a copy first (as above)
        return rototranslate(angle, length, parents)

    def forward(self, beliefs) -> torch.Tensor:
        tool, frames = beliefs[self.intrinsic][0], beliefs[self.body][0]
        if self.orders == 1:
            return self.predict(tool[:, 0], frames[:, 0])
        pred, motion = jvp(self.predict, (tool[:, 0], frames[:, 0]), (tool[:, 1], frames[:, 1]))
        return torch.stack([pred, motion], dim=1)  # (B, 2, E_v, 4)

    def extra_repr(self) -> str:
        return f"{self.body}[{self.entities.tolist()}, {self.parent}] → {self.extrinsic}"


def virtual_units(
    link: VirtualLink,
    init_tool: torch.Tensor,
    init_frames: torch.Tensor,
    pi_extrinsic: Precision,
    *,
    intrinsic: dict | None = None,
    extrinsic: dict | None = None,
    batch_size: int = 1,
) -> tuple[Unit, Unit]:
    """The tool's intrinsic unit (``[θ, l]`` ``(E_v, 2)``) and extrinsic unit (frames ``(E_v, 4)``), named by ``link``.

    Args:
        link: the virtual level's link to the body.
        init_tool: ``(E_v, 2)`` initial ``[θ, l]`` (radians, model units): the length a guess, to be inferred.
        init_frames: ``(E, L, 4)`` the body's initial frames; the virtual frames start at their prediction.
        pi_extrinsic: ``Π`` of ``ε_v = μ_v − T(θ, l)ᵀ μ_e⁽ʰᵃⁿᵈ⁾``.
        intrinsic, extrinsic: further :class:`~pcaif.Unit` arguments (likelihoods, dynamics, orders…).
    """
    count = int(link.entities.numel())
    init_tool = torch.as_tensor(init_tool, dtype=torch.get_default_dtype())
    if init_tool.shape != (count, 2):
        raise ValueError(f"virtual units: init_tool must be ({count}, 2) [angle, length], got {tuple(init_tool.shape)}")
    if not bool((init_tool[:, LENGTH] > 0).all()):
        raise ValueError(f"virtual units: the initial lengths must be > 0, got {init_tool[:, LENGTH].tolist()}")
    frames = link.predict(init_tool.unsqueeze(0), torch.as_tensor(init_frames).to(init_tool).unsqueeze(0))[0].detach()
    unit_i = Unit(link.intrinsic, (count, 2), init_state=init_tool, batch_size=batch_size, **(intrinsic or {}))
    unit_e = Unit(
        link.extrinsic,
        (count, 4),
        init_state=frames,
        prior_x=Prior(pi_extrinsic, mean=link),
        batch_size=batch_size,
        **(extrinsic or {}),
    )
    return unit_i, unit_e


class Follow(nn.Module):
    r"""Dynamics that pull some entries of a state toward others: ``f[target] = k (x[source] − x[target])``, 0 elsewhere.

    E.g. one pathway keeping another's tool (``[θ, l]`` of entity 1 toward entity 0's), or a potential configuration
    holding its hand at the real hand's orientation. The source is taken as given (detached), like the target of a
    :class:`~pcaif.hierarchy.LinkAttractor`: the follower moves, the belief it follows is left to its own evidence.

    Args:
        target, source: indices into one order of the state ``S`` (as ``x[:, *index]``), selecting the same shape.
        gain: ``k``.
    """

    def __init__(self, target: Any, source: Any, gain: float):
        super().__init__()
        if not gain > 0:
            raise ValueError(f"follow: gain must be > 0, got {gain}")
        self.target, self.source, self.gain = _index(target), _index(source), gain
        self._layout: dict[tuple[int, ...], tuple[torch.Tensor, torch.Tensor]] = {}

    def layout(self, shape: tuple[int, ...]) -> tuple[torch.Tensor, torch.Tensor]:
        """``(source of each entry, mask of the targets)`` over the flat state of ``shape`` (each entry its own
        source off the targets, so the pull is a gather: no in-place write, as ``torch.func`` transforms want)."""
        if shape not in self._layout:
            ids = torch.arange(math.prod(shape)).reshape(shape)
            target, source = ids[self.target].reshape(-1), ids[self.source].reshape(-1)
            if target.shape != source.shape:
                raise ValueError(f"follow: target {self.target} and source {self.source} select different shapes in {shape}")
            index, mask = ids.reshape(-1).clone(), torch.zeros(ids.numel(), dtype=torch.bool)
            index[target], mask[target] = source, True
            self._layout[shape] = (index, mask)
        return self._layout[shape]

    def forward(self, x: torch.Tensor, v=None) -> torch.Tensor:
        index, mask = self.layout(tuple(x.shape[1:]))
        flat = x.reshape(x.shape[0], -1)
        pull = self.gain * (flat[:, index.to(x.device)].detach() - flat)
        return torch.where(mask.to(x.device), pull, torch.zeros_like(pull)).reshape(x.shape)

    def extra_repr(self) -> str:
        return f"target={self.target}, source={self.source}, gain={self.gain}"


def _index(index: Any) -> tuple:
    return tuple(index) if isinstance(index, tuple | list) else (index,)


class OrientationNorm(nn.Module):
    r"""``c = |o| − 1`` of the orientations ``o = [cos φ, sin φ]`` of a frames unit's beliefs: for a
    :class:`~pcaif.Constraint` that keeps them unit vectors.

    A frame's orientation entries are two free numbers; only the IE link ties their norm to 1 (through its prior,
    ``R(θ) o_parent``). A pathway that no sense pins (a potential configuration, a virtual level) can lengthen every
    link below a frame by inflating its ``|o|``, which the gradient of a far target finds cheaper than turning the
    angles: the chain then reaches where its angles do not.

    Args:
        unit: the frames unit (``(…, 4)`` states, e.g. ``(E, L, 4)`` or ``(E_v, 4)``).
        entities: the entities (first state axis) to constrain; ``None`` is all.
    """

    def __init__(self, unit: str, entities: Sequence[int] | None = None):
        super().__init__()
        self.unit = unit
        self.register_buffer("entities", None if entities is None else torch.tensor(list(entities)))

    def forward(self, beliefs) -> torch.Tensor:
        frames = beliefs[self.unit][0][:, 0]  # (B, E, …, 4)
        if self.entities is not None:
            frames = frames.index_select(1, self.entities)
        return frames[..., 2:].square().sum(-1).clamp_min(1e-12).sqrt() - 1.0
