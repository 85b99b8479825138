"""Generalized coordinates of motion: paths ``x̃ = [x, x', x'', …]`` stored as ``(B, K, …)`` tensors."""

from __future__ import annotations

import torch

__all__ = ["shift", "shift_by"]


def shift(mu: torch.Tensor) -> torch.Tensor:
    """The derivative operator ``D``: ``D[x, x', …, x⁽ᴷ⁻¹⁾] = [x', x'', …, 0]``.

    Args:
        mu: path ``(B, K, *S)``.

    Returns:
        ``(B, K, *S)`` with every order moved up by one and the last order zero-filled.
    """
    return shift_by(mu, 1)


def shift_by(mu: torch.Tensor, k: int) -> torch.Tensor:
    """``Dᵏ μ̃`` (``k`` applications of :func:`shift`)."""
    if k == 0:
        return mu
    if k >= mu.shape[1]:
        return torch.zeros_like(mu)
    return torch.nn.functional.pad(mu[:, k:], (0, 0) * (mu.dim() - 2) + (0, k))  # k zero orders after the last
