"""Policies: sequences of actions, one action per state factor and time step, with habits ``E``."""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import torch
from torch import nn

from .model import NORMALISATION_ATOL

__all__ = ["Policies"]


class Policies(nn.Module):
    """``P`` policies of horizon ``T`` over ``F`` factors, and the habit prior ``E`` over them.

    Policies are sequences of actions, not state–action maps (``eq:disc_gen``): ``actions[π, τ, f]`` is the
    control applied to factor ``f`` at the ``τ``-th future step under policy ``π``.

    Args:
        actions: ``(P, T, F)`` integer tensor, or a nested list of the same shape.
        num_controls: ``U_f`` of every factor; every action must lie in ``[0, U_f)``.
        habits: ``E``, ``(P,)`` or ``(B, P)`` non-negative and summing to 1; ``None`` = uniform.

    Example:
        >>> Policies.enumerate([4, 1], horizon=2).actions.shape
        torch.Size([16, 2, 2])
    """

    def __init__(
        self, actions, num_controls: Sequence[int], habits: torch.Tensor | None = None, atol: float = NORMALISATION_ATOL
    ):
        super().__init__()
        actions = torch.as_tensor(actions, dtype=torch.long)
        num_controls = [int(u) for u in num_controls]
        _check_actions(actions, num_controls)
        self.num_controls = num_controls
        self.register_buffer("actions", actions)
        P = actions.shape[0]
        habits = torch.full((P,), 1.0 / P) if habits is None else torch.as_tensor(habits)
        habits = habits if habits.is_floating_point() else habits.to(torch.get_default_dtype())
        _check_habits(habits, P, atol)
        self.register_buffer("habits", habits if habits.dim() == 2 else habits.unsqueeze(0))

    @classmethod
    def enumerate(cls, num_controls: Sequence[int], horizon: int, habits: torch.Tensor | None = None) -> Policies:
        """Every combination of actions over ``horizon`` steps: ``P = (Π_f U_f)^T`` policies.

        The order is that of ``itertools.product`` over ``(τ, f)`` with ``τ`` slowest (pymdp's order).
        """
        if horizon < 1:
            raise ValueError(f"policies: horizon must be >= 1, got {horizon}")
        F = len(num_controls)
        flat = itertools.product(*[range(u) for u in list(num_controls) * horizon])
        actions = [[combo[t * F : (t + 1) * F] for t in range(horizon)] for combo in flat]
        return cls(actions, num_controls, habits)

    @property
    def num_policies(self) -> int:
        return self.actions.shape[0]

    @property
    def horizon(self) -> int:
        return self.actions.shape[1]

    @property
    def num_factors(self) -> int:
        return self.actions.shape[2]

    def extra_repr(self) -> str:
        return f"P={self.num_policies}, horizon={self.horizon}, controls={self.num_controls}"


def _check_actions(actions: torch.Tensor, num_controls: list[int]) -> None:
    if actions.dim() != 3 or actions.shape[0] == 0 or actions.shape[1] == 0:
        raise ValueError(f"policies: expected actions of shape (P, T, F) with P, T >= 1, got {tuple(actions.shape)}")
    if actions.shape[2] != len(num_controls):
        raise ValueError(f"policies: actions have {actions.shape[2]} factors, the model has {len(num_controls)}")
    for f, u in enumerate(num_controls):
        a = actions[..., f]
        if (a < 0).any() or (a >= u).any():
            raise ValueError(f"policies: actions of factor {f} must lie in [0, {u}), got {a.min().item()}..{a.max().item()}")


def _check_habits(habits: torch.Tensor, P: int, atol: float) -> None:
    if habits.dim() not in (1, 2) or habits.shape[-1] != P:
        raise ValueError(f"E (habits): expected shape ([B,] {P}), got {tuple(habits.shape)}")
    if not torch.isfinite(habits).all() or (habits < 0).any():
        raise ValueError("E (habits): must be finite and non-negative")
    sums = habits.sum(-1)
    if ((sums - 1).abs() > atol).any():
        raise ValueError(f"E (habits): must sum to 1 within {atol:g}, got sums {sums.flatten()[:5].tolist()}")
