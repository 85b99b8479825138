"""One inference-and-planning pass as a pure function of the model, the prior and the evidence.

The agent calls it once a step (eagerly, or ``torch.compile``-d by :meth:`DiscreteAgent.compile_update`);
everything random (action sampling) and everything stateful (storage, learning) stays outside.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import torch

from .action import action_marginals
from .efe import PolicyEvaluation, PrefixLevel, evaluate_policies, marginal_next_state, policy_posterior
from .inference import Evidence, exact_posterior, free_energy_from_log_likelihood, log_likelihood, posterior
from .model import DiscreteModel
from .policies import Policies

__all__ = ["StepResult", "infer_and_plan"]


class StepResult(NamedTuple):
    qs: list[torch.Tensor]  #: ``F`` posterior marginals ``(B, S_f)``
    complexity: torch.Tensor  #: ``(B,)``
    inaccuracy: torch.Tensor  #: ``(B,)``
    evaluation: PolicyEvaluation  #: risk, ambiguity ``(B, P)`` and first predicted states
    q_pi: torch.Tensor  #: ``(B, P)``
    marginals: list[torch.Tensor]  #: ``F`` action marginals ``(B, U_f)``
    next_state: list[torch.Tensor]  #: ``F`` marginal predicted next states ``Σ_π q(π) s_{π,τ+1}`` ``(B, S_f)``
    priors_by_action: list[torch.Tensor]  #: ``F`` next empirical priors for every action, ``(B, U_f, S_f)``


def infer_and_plan(
    model: DiscreteModel,
    policies: Policies,
    prior: Sequence[torch.Tensor],
    evidence: Evidence,
    gamma: float,
    iterations: int,
    tree: list[PrefixLevel] | None = None,
    onehots: list[torch.Tensor] | None = None,
    exact: bool = False,
) -> StepResult:
    """State inference (the update after ``eq:disc_fe``), ``G`` (``eq:exp``), ``q(π)``, the action marginals,
    the marginal predicted next state and the next empirical prior ``B_u s`` for every action ``u``.

    Args:
        prior: empirical prior ``F × (B, S_f)``; evidence: per modality an index, a log-evidence or ``None``,
            already checked (:func:`~pcaif.discrete.inference.check_evidence`): the check is data-dependent and
            stays outside this function, which may be compiled.
        gamma: policy precision; iterations: fixed-point iterations of the multi-factor state update.
        tree, onehots: :func:`~pcaif.discrete.policy_tree` and
            :func:`~pcaif.discrete.action.first_actions`, if already computed.
        exact: Bayes' rule over the joint state (:func:`~pcaif.discrete.inference.exact_posterior`) instead
            of the mean-field fixed point.
    """
    ll = log_likelihood(model, evidence, prior[0].shape[0], check=False)
    if exact:
        qs, complexity, inaccuracy = exact_posterior(ll, prior)
    else:
        qs = posterior(ll, prior, iterations)
        complexity, inaccuracy = free_energy_from_log_likelihood(qs, prior, ll)
    evaluation = evaluate_policies(model, qs, policies, tree, check=False)  # qs are the posterior just computed
    q_pi = policy_posterior(evaluation.G, policies.habits, gamma)
    marginals = action_marginals(q_pi, policies, onehots)
    next_state = marginal_next_state(q_pi, evaluation.next_states)
    by_action = [(bt @ q.unsqueeze(1).unsqueeze(-1)).squeeze(-1) for bt, q in zip(model._B_T, qs, strict=True)]
    return StepResult(qs, complexity, inaccuracy, evaluation, q_pi, marginals, next_state, by_action)
