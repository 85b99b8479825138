r"""Learning ``A`` and ``D`` by Dirichlet counts, and the smoothing that gives ``D`` its evidence.

``pA_m ← pA_m + η o_m ⊗ s`` at every step (``o_m`` the one-hot outcome, or the outcome posterior
``σ(ln A s + l)`` for log evidence, ``s`` the factorised posterior); ``pD_f ← pD_f + η q(s_1^f | o_{1:T})``
at the end of a trial, with the first state smoothed over the trial (forward filtering, backward
smoothing; exact for one factor, factor-wise under mean field). The model then uses the Dirichlet means
``A = pA / Σ_o pA`` and ``D = pD / Σ pD``.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from .inference import joint
from .model import EPS

__all__ = ["dirichlet_mean", "likelihood_counts", "prior_counts", "smooth"]


def dirichlet_mean(counts: torch.Tensor, axis: int = 1) -> torch.Tensor:
    """Expected probabilities of Dirichlet ``counts``, normalised along ``axis`` (the outcome or state axis)."""
    return counts / counts.sum(axis, keepdim=True)


def likelihood_counts(
    pA: Sequence[torch.Tensor], outcomes: Sequence[torch.Tensor | None], qs: Sequence[torch.Tensor], lr: float = 1.0
) -> list[torch.Tensor]:
    """``pA_m + η o_m ⊗ s``: ``M`` tensors ``(B, O_m, S_1, …, S_F)``.

    Args:
        pA: counts ``(B_m, O_m, S…)``; a shared ``B_m = 1`` becomes per agent.
        outcomes: per modality a distribution ``(B, O_m)`` (one-hot for an observation) or ``None`` (no update).
        qs: posterior marginals ``(B, S_f)``.
    """
    j = joint(qs)  # (B, N)
    out = []
    for p, o in zip(pA, outcomes, strict=True):
        if o is None:
            out.append(p)
            continue
        counts = (o.to(j).unsqueeze(-1) * j.unsqueeze(1)).reshape(j.shape[0], *p.shape[1:])
        out.append(p + lr * counts)
    return out


def prior_counts(pD: Sequence[torch.Tensor], q_first: Sequence[torch.Tensor], lr: float = 1.0) -> list[torch.Tensor]:
    """``pD_f + η q(s_1^f)``: ``F`` tensors ``(B, S_f)``."""
    return [p + lr * q for p, q in zip(pD, q_first, strict=True)]


def smooth(filtered: Sequence[torch.Tensor], transitions: Sequence[torch.Tensor]) -> list[torch.Tensor]:
    """Backward smoothing of one factor: ``q(s_t | o_{1:T})`` from the filtered ``q(s_t | o_{1:t})``.

    ``γ_T = α_T``, ``γ_t = α_t ⊙ M_tᵀ (γ_{t+1} ⊘ M_t α_t)`` with ``M_t`` the transition from ``t`` to ``t+1``.

    Args:
        filtered: ``T`` tensors ``(B, S)``.
        transitions: ``T − 1`` tensors ``(B, S, S)``, ``M_t[b, s', s] = p(s_{t+1} = s' | s_t = s)``.

    Returns:
        ``T`` tensors ``(B, S)``.
    """
    if len(transitions) != len(filtered) - 1:
        raise ValueError(f"smooth: {len(filtered)} filtered steps need {len(filtered) - 1} transitions, got {len(transitions)}")
    gamma = [filtered[-1]]
    for alpha, M in zip(reversed(filtered[:-1]), reversed(transitions), strict=True):
        predicted = (M @ alpha.unsqueeze(-1)).squeeze(-1)
        ratio = gamma[0] / predicted.clamp_min(EPS)
        g = alpha * (M.transpose(1, 2) @ ratio.unsqueeze(-1)).squeeze(-1)
        gamma.insert(0, g / g.sum(-1, keepdim=True))
    return gamma
