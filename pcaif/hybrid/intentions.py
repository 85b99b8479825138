r"""Intentions for hybrid units: "stay" ``i_stay(x) = x`` (``f_stay = 0``) and postures that set some entries."""

from __future__ import annotations

import torch

from ..core.intention import Intentions

__all__ = ["posture_intentions", "stay_intention", "with_stay"]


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


def posture_intentions(targets: torch.Tensor, gain: float = 1.0) -> Intentions:
    """Intentions that move some entries to targets and keep the rest: ``i_m(x)_j = x_j + k (ρ_{m,j} − x_j)``
    where ``ρ_{m,j}`` is given, ``x_j`` where it is NaN.

    So ``f_m = i_m(x) − x = k (ρ_m − x)`` on the set entries and 0 on the kept ones (``k = 1``: ``i_m(x) = ρ_m``).
    E.g. "open hand" and "closed hand" over an intrinsic level of arm and finger angles: the finger angles
    set, the arm's kept; an all-NaN row is *stay*.

    Args:
        targets: ``ρ`` ``(M, n)``, NaN for "keep".
        gain: ``k`` (the reference code's ``λ_int``, ``λ_ext``).
    """
    targets = torch.as_tensor(targets, dtype=torch.get_default_dtype())
    if targets.dim() != 2:
        raise ValueError(f"posture intentions: targets must be (M, n), got {tuple(targets.shape)}")
    keep = torch.isnan(targets).to(targets.dtype)
    weights = torch.diag_embed(keep + (1 - keep) * (1 - gain))  # (M, n, n): kept entries pass, set ones decay by k
    return Intentions(weights, gain * torch.nan_to_num(targets, nan=0.0))
