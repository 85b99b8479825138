"""Action selection: the marginal over policies of each factor's first action, then argmax or a sample."""

from __future__ import annotations

import torch

from .model import log_stable
from .policies import Policies

__all__ = ["action_marginals", "first_actions", "select_action", "ACTION_MODES"]

ACTION_MODES = ("deterministic", "stochastic")


def first_actions(policies: Policies, dtype: torch.dtype) -> list[torch.Tensor]:
    """One-hot first actions of every policy: ``F`` tensors ``(P, U_f)``."""
    first = policies.actions[:, 0]  # (P, F)
    return [torch.nn.functional.one_hot(first[:, f], u).to(dtype) for f, u in enumerate(policies.num_controls)]


def action_marginals(q_pi: torch.Tensor, policies: Policies, onehots: list[torch.Tensor] | None = None) -> list[torch.Tensor]:
    """``p(u_f) = Σ_π q(π) [π_{0,f} = u]``: ``F`` tensors ``(B, U_f)`` from ``q(π) (B, P)``.

    Args:
        onehots: :func:`first_actions` of ``policies``, if already computed.
    """
    onehots = first_actions(policies, q_pi.dtype) if onehots is None else onehots
    return [q_pi @ h.to(q_pi.device) for h in onehots]


def select_action(
    marginals: list[torch.Tensor],
    mode: str = "deterministic",
    precision: float = 1.0,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """One action per factor, ``(B, F)`` long.

    Args:
        marginals: :func:`action_marginals`.
        mode: ``"deterministic"`` (argmax; ties go to the lowest index) or ``"stochastic"``
            (a sample of ``σ(α ln p(u))``, i.e. ``p(u)^α`` renormalised, as pymdp's ``alpha``).
        precision: ``α`` of the stochastic mode.
        generator: the random source of the stochastic mode. The draw happens on the generator's device
            and the actions are moved to the marginals' device, so a CPU generator serves marginals on
            any device (and draws the same actions from the same marginals there).
    """
    if mode not in ACTION_MODES:
        raise ValueError(f"action selection: mode must be one of {ACTION_MODES}, got {mode!r}")
    if mode == "deterministic":
        return torch.stack([p.argmax(-1) for p in marginals], -1)
    device = marginals[0].device if generator is None else generator.device
    probs = [torch.softmax(precision * log_stable(p), -1).to(device) for p in marginals]
    picks = [torch.multinomial(p, 1, generator=generator)[:, 0] for p in probs]
    return torch.stack(picks, -1).to(marginals[0].device)
