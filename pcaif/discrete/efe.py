r"""Expected free energy of policies (``eq:exp``) and the posterior over policies (``eq:disc_gen``).

For each policy the factorised state is rolled forward through its actions, ``s_{π,τ} = B_{π,τ} s_{π,τ−1}``
from the current posterior (the exact prediction: no outcomes are observed in the future, and with
factor-wise transitions a factorised state stays factorised), and at every future step

``G_π += D_KL[q(o_τ|π) ‖ σ(C)] + E_{q(s_τ|π)}[H[p(o_τ|s_τ)]] = v_{π,τ}·(ln v_{π,τ} − ln σ(C)) + s_{π,τ}·H_A``

summed over the modalities, with ``v_{π,τ} = A s_{π,τ}`` the predicted outcomes (risk + ambiguity). Then
``q(π) = σ(−γ G + ln E)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import torch

from .inference import _contract, joint
from .model import DiscreteModel, log_stable
from .policies import Policies

__all__ = ["PolicyEvaluation", "policy_transitions", "evaluate_policies", "policy_posterior", "marginal_next_state"]


class PolicyEvaluation(NamedTuple):
    risk: torch.Tensor  #: ``(B, P)`` summed over the horizon and the modalities
    ambiguity: torch.Tensor  #: ``(B, P)``
    next_states: list[torch.Tensor]  #: ``F`` tensors ``(B, P, S_f)``: ``s_{π,τ+1}``, the first predicted step

    @property
    def G(self) -> torch.Tensor:
        """Expected free energy ``(B, P)`` = risk + ambiguity."""
        return self.risk + self.ambiguity


def policy_transitions(model: DiscreteModel, policies: Policies) -> list[list[torch.Tensor]]:
    """The transition matrices each policy applies: ``[τ][f]`` → ``(B_m, P, S_f, S_f)``.

    Depends only on ``B`` and the policies, so an agent computes it once.
    """
    acts = policies.actions.to(model.B_0.device)
    return [[bt[:, acts[:, t, f]] for f, bt in enumerate(model._B_T)] for t in range(policies.horizon)]


def _transition(mats: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
    """``mats (B_m, P, S, S)`` applied to ``s (B, P, S)``."""
    if mats.shape[0] == 1:
        return torch.einsum("pij,bpj->bpi", mats[0], s)
    return (mats @ s.unsqueeze(-1)).squeeze(-1)


def _step_terms(model: DiscreteModel, s: Sequence[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
    """Risk and ambiguity ``(B, P)`` of one future step with factorised states ``(B, P, S_f)``."""
    j = joint(s)  # (B, P, N)
    v = _contract(j, model._A_flat)  # (B, P, ΣO): every modality's A s
    risk = (v * (log_stable(v) - model._log_C.unsqueeze(1))).sum(-1)
    H = model._ambiguity
    ambiguity = j @ H[0] if H.shape[0] == 1 else (j * H.unsqueeze(1)).sum(-1)
    return risk, ambiguity


def evaluate_policies(
    model: DiscreteModel,
    qs: Sequence[torch.Tensor],
    policies: Policies,
    transitions: list[list[torch.Tensor]] | None = None,
) -> PolicyEvaluation:
    """Risk and ambiguity of every policy from the current posterior ``qs`` (``F`` tensors ``(B, S_f)``).

    Args:
        transitions: :func:`policy_transitions` of ``model`` and ``policies``, if already computed.
    """
    transitions = policy_transitions(model, policies) if transitions is None else transitions
    P = policies.num_policies
    s = [q.unsqueeze(1).expand(-1, P, -1) for q in qs]  # (B, P, S_f)
    risk = ambiguity = 0.0
    next_states = None
    for mats in transitions:
        s = [_transition(m, q) for m, q in zip(mats, s, strict=True)]
        next_states = s if next_states is None else next_states
        r, a = _step_terms(model, s)
        risk, ambiguity = risk + r, ambiguity + a
    return PolicyEvaluation(risk, ambiguity, next_states)


def policy_posterior(G: torch.Tensor, habits: torch.Tensor, gamma: float | torch.Tensor = 1.0) -> torch.Tensor:
    """``q(π) = σ(−γ G + ln E)``: ``(B, P)`` from ``G (B, P)`` and habits ``E (B or 1, P)``.

    ``ln E`` is taken as ``ln max(E, EPS)`` (a habit of zero rules a policy out up to ``EPS``).
    """
    gamma = torch.as_tensor(gamma, dtype=G.dtype, device=G.device)
    gamma = gamma.unsqueeze(-1) if gamma.dim() == 1 else gamma
    return torch.softmax(-gamma * G + log_stable(habits.to(G)), -1)


def marginal_next_state(q_pi: torch.Tensor, next_states: Sequence[torch.Tensor]) -> list[torch.Tensor]:
    """``s_{τ+1} = Σ_π q(π) s_{π,τ+1}``: ``F`` tensors ``(B, S_f)`` (the state the hybrid interface predicts from)."""
    return [torch.einsum("bp,bps->bs", q_pi, s) for s in next_states]
