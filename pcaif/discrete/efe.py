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

from .inference import joint
from .model import DiscreteModel, log_stable
from .policies import Policies

__all__ = [
    "PolicyEvaluation",
    "PrefixLevel",
    "check_posteriors",
    "evaluate_policies",
    "marginal_next_state",
    "policy_posterior",
    "policy_tree",
]


class PolicyEvaluation(NamedTuple):
    risk: torch.Tensor  #: ``(B, P)`` summed over the horizon and the modalities
    ambiguity: torch.Tensor  #: ``(B, P)``
    next_states: list[torch.Tensor]  #: ``F`` tensors ``(B, P, S_f)``: ``s_{π,τ+1}``, the first predicted step

    @property
    def G(self) -> torch.Tensor:
        """Expected free energy ``(B, P)`` = risk + ambiguity."""
        return self.risk + self.ambiguity


class PrefixLevel(NamedTuple):
    """The distinct action prefixes of length ``τ + 1`` (``K`` of them) of a policy set."""

    parent: torch.Tensor  #: ``(K,)`` index of each prefix's own prefix at the level before (zeros at ``τ = 0``)
    index: torch.Tensor  #: ``(P,)`` the prefix of every policy
    transitions: list[torch.Tensor]  #: per factor, the prefix's last transition, transposed: ``(K, S, S)`` or ``(B, K, S, S)``


def policy_tree(model: DiscreteModel, policies: Policies) -> list[PrefixLevel]:
    """The policies as a tree of shared prefixes, one :class:`PrefixLevel` per future step.

    Policies that begin alike predict the same states until they part, so each distinct prefix is
    rolled forward once: with all ``U^T`` sequences, ``U + U² + … + U^T`` predictions instead of
    ``T U^T``. Transitions are stored transposed for right-multiplication, ``M[k, s, s'] = B[s', s, u_k]``.
    Depends only on ``B`` and the policies, so an agent computes it once.
    """
    acts = policies.actions.to(model.B_0.device)
    levels, previous = [], torch.zeros(policies.num_policies, dtype=torch.long, device=acts.device)
    for t in range(policies.horizon):
        prefixes, index = torch.unique(acts[:, : t + 1].flatten(1), dim=0, return_inverse=True)
        first = torch.zeros(len(prefixes), dtype=torch.long, device=acts.device).scatter_(
            0, index, torch.arange(len(index), device=acts.device)
        )
        last = acts[first, t]  # (K, F): the action each prefix ends with
        mats = [bt[:, last[:, f]].transpose(-1, -2).contiguous() for f, bt in enumerate(model._B_T)]
        levels.append(PrefixLevel(previous[first], index, [m[0] if m.shape[0] == 1 else m for m in mats]))
        previous = index
    return levels


def _transition(M: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
    """``s (K, B, S)`` through the transposed transitions ``M`` of :func:`policy_tree`: ``(K, B, S)``."""
    if M.dim() == 3:
        return torch.bmm(s, M)
    return torch.einsum("pbj,bpji->pbi", s, M)


def _per_policy(x: torch.Tensor, M: torch.Tensor) -> torch.Tensor:
    """``x (P, B, N)`` against ``M (B_m, N, K)``, ``B_m ∈ {1, B}``: ``(P, B, K)``."""
    if M.shape[0] == 1:
        return x @ M[0]
    return (x.transpose(0, 1) @ M).transpose(0, 1)


def _step_terms(model: DiscreteModel, s: Sequence[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
    """One future step with factorised states ``(P, B, S_f)``: ``Σ_o v ln v (P, B)`` and the state costs
    ``(P, B, 2)`` = ``[s·H_A, s·A_flatᵀ ln σ(C)]``, so that risk = first − costs[1] and ambiguity = costs[0]."""
    j = joint(s)  # (P, B, N)
    v = _per_policy(j, model._A_flat_T)  # (P, B, ΣO): every modality's A s
    return torch.xlogy(v, v).sum(-1), _per_policy(j, model._state_costs)


def evaluate_policies(
    model: DiscreteModel,
    qs: Sequence[torch.Tensor],
    policies: Policies,
    tree: list[PrefixLevel] | None = None,
    check: bool = True,
) -> PolicyEvaluation:
    """Risk and ambiguity of every policy from the current posterior ``qs`` (``F`` tensors ``(B, S_f)``).

    Each distinct action prefix is rolled forward once (:func:`policy_tree`); states are laid out
    ``(K, B, S_f)`` so that each transition is one batched matrix product.

    Args:
        tree: :func:`policy_tree` of ``model`` and ``policies``, if already computed.
        check: validate ``qs`` (:func:`check_posteriors`); the check is data-dependent, so a compiled caller
            that made ``qs`` itself passes ``False``.

    Raises:
        ValueError: ``qs`` is not ``F`` tensors ``(B, S_f)`` of distributions (see :func:`check_posteriors`).
    """
    if check:
        check_posteriors(model, qs)
    tree = policy_tree(model, policies) if tree is None else tree
    s = [q.unsqueeze(0) for q in qs]  # (1, B, S_f): the root
    negentropy = costs = next_states = None
    for level in tree:
        s = [_transition(m, q.index_select(0, level.parent)) for m, q in zip(level.transitions, s, strict=True)]
        n, c = _step_terms(model, s)  # (K, B), (K, B, 2)
        if next_states is None:
            next_states = s
        else:  # accumulate along the tree: each prefix adds its last step to its parent's sum
            n, c = n + negentropy.index_select(0, level.parent), c + costs.index_select(0, level.parent)
        negentropy, costs = n, c
    last = tree[-1].index
    risk = (negentropy - costs[..., 1]).index_select(0, last).T
    ambiguity = costs[..., 0].index_select(0, last).T
    first = tree[0].index
    return PolicyEvaluation(risk, ambiguity, [x.index_select(0, first).transpose(0, 1) for x in next_states])


def check_posteriors(model: DiscreteModel, qs: Sequence[torch.Tensor]) -> None:
    """Raise ``ValueError`` unless ``qs`` holds one floating tensor ``(B, S_f)`` per state factor of ``model``, with
    one batch size ``B`` that fits the model's (1 or ``B``), and each row a distribution (finite, >= 0, summing to 1
    within the model's ``atol``). The message names the factor, the expected shape and what was found."""
    if isinstance(qs, torch.Tensor) or not isinstance(qs, Sequence):
        raise ValueError(
            f"qs: expected a list of {model.num_factors} tensors (B, S_f), one per state factor, got {type(qs).__name__}"
        )
    if len(qs) != model.num_factors:
        raise ValueError(f"qs: expected {model.num_factors} tensors, one per state factor, got {len(qs)}")
    for f, (q, states) in enumerate(zip(qs, model.num_states, strict=True)):
        if not isinstance(q, torch.Tensor):
            raise ValueError(f"qs[{f}]: expected a torch tensor (B, {states}), got {type(q).__name__}")
        if q.dim() != 2 or q.shape[1] != states:
            hint = f"; add the batch axis, e.g. qs[{f}][None]" if q.dim() == 1 and q.shape[0] == states else ""
            raise ValueError(f"qs[{f}] (factor {f}): expected shape (B, {states}), got {tuple(q.shape)}{hint}")
        if not q.is_floating_point() or not torch.isfinite(q).all() or (q < 0).any():
            raise ValueError(f"qs[{f}] (factor {f}): expected finite, non-negative probabilities of a floating dtype")
        sums = q.sum(1)
        bad = ((sums - 1).abs() > model.atol).nonzero().flatten().tolist()
        if bad:
            shown = ", ".join(f"row {b}: {sums[b].item():.6g}" for b in bad[:3]) + (
                f" (and {len(bad) - 3} more)" if len(bad) > 3 else ""
            )
            raise ValueError(f"qs[{f}] (factor {f}): each row must sum to 1 within {model.atol:g}; {shown}")
    sizes = {int(q.shape[0]) for q in qs}
    model_sizes = {int(t.shape[0]) for t in (*model.A, *model.B, *model.C, *model.D)} - {1}
    if len(sizes) > 1 or (model_sizes and sizes != model_sizes):
        want = f"{model_sizes.pop()} (the model's)" if model_sizes else "one common size"
        raise ValueError(f"qs: batch sizes must be {want}, got {[int(q.shape[0]) for q in qs]}")


def policy_posterior(G: torch.Tensor, habits: torch.Tensor, gamma: float | torch.Tensor = 1.0) -> torch.Tensor:
    """``q(π) = σ(−γ G + ln E)``: ``(B, P)`` from ``G (B, P)`` and habits ``E (B or 1, P)``.

    ``ln E`` is taken as ``ln max(E, EPS)`` (a habit of zero rules a policy out up to ``EPS``).
    """
    gamma = torch.as_tensor(gamma, dtype=G.dtype, device=G.device)
    gamma = gamma.unsqueeze(-1) if gamma.dim() == 1 else gamma
    return torch.softmax(-gamma * G + log_stable(habits.to(G)), -1)


def marginal_next_state(q_pi: torch.Tensor, next_states: Sequence[torch.Tensor]) -> list[torch.Tensor]:
    """``s_{τ+1} = Σ_π q(π) s_{π,τ+1}``: ``F`` tensors ``(B, S_f)`` (the state the hybrid interface predicts from)."""
    return [(q_pi.unsqueeze(1) @ s).squeeze(1) for s in next_states]
