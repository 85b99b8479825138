r"""Learning ``A`` and ``D`` by Dirichlet counts, and the smoothing that gives ``D`` its evidence.

``pA_m ← pA_m + η o_m ⊗ s`` at every step (``o_m`` the one-hot outcome, or the outcome posterior
``σ(ln A s + l)`` for log evidence, ``s`` the factorised posterior); ``pD_f ← pD_f + η q(s_1^f | o_{1:T})``
at the end of a trial, with the first state smoothed over the trial (forward filtering, backward
smoothing; exact for one factor, factor-wise under mean field). The model then uses the Dirichlet means
``A = pA / Σ_o pA`` and ``D = pD / Σ pD``.

**Why the soft outcome is** ``σ(ln A s + l)``. With ``q(A_m) = Dir(pA_m)`` and prior ``Dir(pA⁰_m)``, ``A`` enters the
free energy (``eq:disc_fe``) only through ``KL[Dir(pA) ‖ Dir(pA⁰)] − Σ_τ o_τ · E_q[ln A] s_τ``; the Dirichlet is
conjugate to the categorical, so the stationary point is ``pA = pA⁰ + Σ_τ o_τ ⊗ s_τ`` whatever ``o_τ`` is, a
one-hot outcome or a distribution (pymdp's ``update_obs_likelihood_dirichlet`` with ``categorical_obs``). For
a modality seen through log evidence ``l`` (a hybrid level's cause, ``eq:log_ev``) the outcome the model is
given is the paper's ``v_τ = σ(ln A s_τ + l_τ)`` (``eq:disc_fe`` is written in ``v_τ``): the posterior over the
outcome from the prior ``s_τ`` the step ran under and the evidence, i.e. the outcome marginal of the exact
``p(o, s | l) ∝ s_τ(s) A_{os} e^{l_o}``. The normalised likelihood ``σ(l)`` is that posterior under a flat
``A s_τ``. The counts ``v_τ ⊗ q(s_τ)`` are the mean-field (product of marginals) estimate of the joint's
``p(o, s | l)``; the two agree when the outcome is certain (one-hot, the ordinary discrete case) or the prior
``s_τ`` is.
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
