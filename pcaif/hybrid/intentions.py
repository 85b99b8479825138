r"""The "stay" intention ``i_stay(x) = x``: the wish to keep the current state (``f_stay = 0``)."""

from __future__ import annotations

import torch

from ..core.intention import Intentions

__all__ = ["stay_intention", "with_stay"]


def stay_intention(size: int, dtype: torch.dtype | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """``(W, b)`` of the identity intention over ``size`` flattened state entries: ``(1, n, n)`` and ``(1, n)``."""
    return torch.eye(size, dtype=dtype).unsqueeze(0), torch.zeros(1, size, dtype=dtype)


def with_stay(intentions: Intentions, first: bool = False) -> Intentions:
    """A copy of ``intentions`` with ``i_stay(x) = x`` added, last (or ``first``): ``M + 1`` intentions.

    Its reduced prior ``f_stay(x) = i_stay(x) − x = 0`` predicts no motion; as a discrete hidden cause it
    is the *stay* action of discrete models, and the phase of pure perceptual inference at a task's start.
    """
    weights, biases = intentions.weights.detach(), intentions.biases.detach()
    w, b = stay_intention(weights.shape[1], dtype=weights.dtype)
    w, b = w.to(weights.device), b.to(biases.device)
    parts = [(w, b), (weights, biases)] if first else [(weights, biases), (w, b)]
    learnable = isinstance(intentions.weights, torch.nn.Parameter)
    return Intentions(torch.cat([p[0] for p in parts]), torch.cat([p[1] for p in parts]), learnable=learnable)
