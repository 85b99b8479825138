"""Forward kinematics of planar chains, as pure functions of tensors."""

from __future__ import annotations

import torch

__all__ = ["planar_forward_kinematics", "closest_points_on_segments"]


def planar_forward_kinematics(angles: torch.Tensor, lengths: torch.Tensor, base: torch.Tensor | None = None) -> torch.Tensor:
    """Positions of every joint of a planar serial chain.

    Joint ``j`` rotates by ``angles[..., j]`` relative to its parent link (radians), so the absolute
    orientation of link ``j`` is ``Σ_{i≤j} angles[..., i]``.

    Args:
        angles: ``(..., J)`` relative joint angles.
        lengths: ``(J,)`` or ``(..., J)`` link lengths.
        base: ``(..., 2)`` position of the first joint (default: the origin).

    Returns:
        ``(..., J + 1, 2)``: the base, then the end of every link (the last row is the end effector).
    """
    phi = torch.cumsum(angles, dim=-1)
    steps = torch.stack([torch.cos(phi), torch.sin(phi)], dim=-1) * lengths.unsqueeze(-1)  # (..., J, 2)
    joints = torch.cumsum(steps, dim=-2)
    origin = torch.zeros_like(joints[..., :1, :]) if base is None else base.unsqueeze(-2).expand_as(joints[..., :1, :])
    return torch.cat([origin, joints + origin], dim=-2)


def closest_points_on_segments(start: torch.Tensor, end: torch.Tensor, point: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The point of each segment ``[start, end]`` closest to ``point``, all broadcast together.

    Returns:
        ``(t (..., 1), closest (..., 2))`` with ``closest = start + t (end − start)``, ``t`` in ``[0, 1]``.
    """
    d = end - start
    t = (((point - start) * d).sum(-1, keepdim=True) / d.square().sum(-1, keepdim=True).clamp_min(1e-12)).clamp(0, 1)
    return t, start + t * d
