"""The discrete level of Chapter 4.2 (``sec:dyn_plan``): a POMDP generative model, policies as action
sequences, state inference, expected free energy and the policy posterior, action selection and Dirichlet
learning, batched in torch. See ``docs/discrete.md``.

Example:
    >>> import torch
    >>> from pcaif.discrete import DiscreteAgent, DiscreteModel, Policies, tmaze
    >>> w = tmaze()
    >>> model = DiscreteModel(w.A, w.B, w.C, w.D)
    >>> agent = DiscreteAgent(model, Policies.enumerate(model.num_controls, 2), w.modalities, batch_size=3)
    >>> out = agent.step({"location": torch.zeros(3, dtype=torch.long)})
    >>> out.action.tolist()  # every agent goes to the cue first
    [[3.0, 0.0], [3.0, 0.0], [3.0, 0.0]]
"""

from .action import action_marginals, select_action
from .agent import NEW_TRIAL, DiscreteAgent, DiscreteSettings
from .efe import PolicyEvaluation, PrefixLevel, evaluate_policies, marginal_next_state, policy_posterior, policy_tree
from .inference import (
    free_energy_terms,
    infer_states,
    joint,
    log_likelihood,
    outcome_posterior,
    predict_states,
    predicted_outcomes,
)
from .learning import dirichlet_mean, likelihood_counts, prior_counts, smooth
from .model import EPS, DiscreteModel, noisy_outcome
from .policies import Policies
from .process import CategoricalProcess
from .step import StepResult, infer_and_plan
from .worlds import WorldSpec, grid_world, tmaze

__all__ = [
    "EPS",
    "NEW_TRIAL",
    "CategoricalProcess",
    "DiscreteAgent",
    "DiscreteModel",
    "noisy_outcome",
    "DiscreteSettings",
    "Policies",
    "PolicyEvaluation",
    "PrefixLevel",
    "StepResult",
    "WorldSpec",
    "action_marginals",
    "dirichlet_mean",
    "evaluate_policies",
    "free_energy_terms",
    "grid_world",
    "infer_and_plan",
    "infer_states",
    "joint",
    "likelihood_counts",
    "log_likelihood",
    "marginal_next_state",
    "outcome_posterior",
    "policy_posterior",
    "policy_tree",
    "predict_states",
    "predicted_outcomes",
    "prior_counts",
    "select_action",
    "smooth",
    "tmaze",
]
