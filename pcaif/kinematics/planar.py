"""Forward kinematics of planar chains, as pure functions of tensors."""

from __future__ import annotations

import torch

__all__ = ["planar_forward_kinematics"]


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
