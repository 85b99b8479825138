"""Kinematic trees (chains and branching bodies) from a spec, and their level-parallel kinematics.

A body is a list of links; link ``j`` has a parent (``-1`` for the base), a length and a joint angle
relative to its parent. Everything is computed for all links at once: absolute orientations and joint
positions are sums over ancestors, i.e. products with the constant ancestor matrix ``A`` (``A[j, k] = 1``
when ``k`` is ``j`` or one of its ancestors), so the cost does not grow with the depth in Python.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import torch

__all__ = ["LinkSpec", "BodySpec", "chain", "tree_forward_kinematics"]


@dataclass
class LinkSpec:
    """One link: ``parent`` is the index of the parent link (``-1`` for the base)."""

    name: str
    parent: int
    length: float
    init_deg: float = 0.0
    limits_deg: list[float] = field(default_factory=lambda: [-180.0, 180.0])


class BodySpec:
    """A validated kinematic tree.

    Args:
        links: the links, in any order; a parent may be given by index or by name.

    Raises:
        ValueError: unknown parent, cycle, non-positive length, bad limits or duplicate names, naming
            the link.
    """

    def __init__(self, links: Sequence[LinkSpec | dict]):
        links = [LinkSpec(**link) if isinstance(link, dict) else link for link in links]
        if not links:
            raise ValueError("body: at least one link is needed")
        names = [link.name for link in links]
        if len(set(names)) != len(names):
            raise ValueError(f"body: link names must be unique, got {names}")
        index = {n: i for i, n in enumerate(names)}
        parents = []
        for link in links:
            parent = index.get(link.parent, link.parent) if isinstance(link.parent, str) else link.parent
            if not isinstance(parent, int) or not -1 <= parent < len(links):
                raise ValueError(f"body: link '{link.name}' has unknown parent {link.parent!r}")
            if link.length <= 0:
                raise ValueError(f"body: link '{link.name}' has non-positive length {link.length}")
            if len(link.limits_deg) != 2 or link.limits_deg[0] >= link.limits_deg[1]:
                raise ValueError(f"body: link '{link.name}' needs limits_deg [min, max] with min < max, got {link.limits_deg}")
            parents.append(parent)
        self.links = links
        self.names = names
        self.parents = parents
        self.ancestors = self._ancestor_matrix(parents, names)

    @staticmethod
    def _ancestor_matrix(parents: list[int], names: list[str]) -> torch.Tensor:
        n = len(parents)
        anc = torch.eye(n)
        for j in range(n):
            k, seen = parents[j], {j}
            while k != -1:
                if k in seen:
                    raise ValueError(f"body: the parents of link '{names[j]}' form a cycle")
                seen.add(k)
                anc[j, k] = 1.0
                k = parents[k]
        return anc

    def __len__(self) -> int:
        return len(self.links)

    @property
    def lengths(self) -> list[float]:
        return [link.length for link in self.links]

    @property
    def init_deg(self) -> list[float]:
        return [link.init_deg for link in self.links]

    @property
    def limits_deg(self) -> list[list[float]]:
        return [list(link.limits_deg) for link in self.links]

    @property
    def depth(self) -> int:
        """Number of links on the longest path from the base (counted over ``parents`` in Python, not from
        ``ancestors``: a traced update reads it, and a tensor read there would be data-dependent)."""
        counts = []
        for link in range(len(self.parents)):
            count = 0
            while link != -1:
                link, count = self.parents[link], count + 1
            counts.append(count)
        return max(counts)

    def leaves(self) -> list[int]:
        """Links without children (the tips of the branches)."""
        has_child = set(self.parents)
        return [j for j in range(len(self)) if j not in has_child]


def chain(lengths: Sequence[float], init_deg: Sequence[float] | None = None, limits_deg=None) -> BodySpec:
    """A serial chain: link ``j`` hangs from link ``j − 1``."""
    init_deg = init_deg or [0.0] * len(lengths)
    limits = limits_deg or [[-180.0, 180.0]] * len(lengths)
    return BodySpec(
        [
            LinkSpec(f"link{j}", j - 1, float(length), float(a), list(lim))
            for j, (length, a, lim) in enumerate(zip(lengths, init_deg, limits, strict=True))
        ]
    )


def tree_forward_kinematics(angles: torch.Tensor, lengths: torch.Tensor, ancestors: torch.Tensor, base_angle: float = 0.0):
    """Absolute orientations and end positions of every link of a tree.

    Args:
        angles: ``(..., L)`` joint angles relative to the parent link (radians).
        lengths: ``(L,)`` or ``(..., L)``.
        ancestors: ``(L, L)`` ancestor-or-self matrix of the tree.
        base_angle: orientation of the base frame.

    Returns:
        ``(phi (..., L), ends (..., L, 2))``: absolute orientation and end position of each link, the
        base at the origin.
    """
    phi = angles @ ancestors.T + base_angle  # (..., L)
    steps = torch.stack([torch.cos(phi), torch.sin(phi)], dim=-1) * lengths.unsqueeze(-1)  # (..., L, 2)
    ends = torch.einsum("jk,...kd->...jd", ancestors, steps)
    return phi, ends
