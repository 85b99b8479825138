"""A discrete model that sets a hybrid cause's prior every window (``fig:interface``, the "Flexible hierarchies" loop).

At the end of each window of a :class:`~pcaif.hybrid.HybridAgent` the cause's accumulated log-evidence
``l`` enters the discrete agent as the observation of one modality (hook b); the discrete agent plans,
acts, and the predicted outcome of that modality for the next step, ``A s_{τ+1}``, becomes the cause's
prior ``H_v`` (hook a).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import nn

from ..discrete import DiscreteAgent, predicted_outcomes
from .cause import CategoricalCause

__all__ = ["NO_PLAN", "WindowPlanner"]

NO_PLAN = -1  #: "no previous plan" in :attr:`WindowPlanner.planned`


class WindowPlanner(nn.Module):
    """A window listener of :class:`~pcaif.hybrid.HybridAgent` (a submodule of it) that runs a discrete agent.

    Its state is in buffers (the discrete agent's beliefs and generator, ``planned`` and ``replans``), so
    it moves and checkpoints with the hybrid agent.

    Args:
        agent: the discrete agent; its action factor 0 is the cause's goal.
        evidence: the modality observed through the cause's log-evidence ``(B, N)``; its predicted
            outcome is the cause's next prior.
        observe: returns the other discrete outcomes of the current step, ``{modality: (B,)}``.

    Buffers: ``planned`` ``(B,)``, the next action of the previous best policy (:data:`NO_PLAN` before the
    first window); ``replans`` ``(B,)``, the windows whose chosen action differed from it.
    """

    def __init__(self, agent: DiscreteAgent, evidence: str, observe: Callable[[], dict[str, torch.Tensor]]):
        super().__init__()
        if evidence not in agent.modalities:
            raise ValueError(f"window planner: evidence modality '{evidence}' is not one of {agent.modalities}")
        self.agent, self.evidence, self.observe = agent, evidence, observe
        device = agent.model.B_0.device
        self.register_buffer("planned", torch.full((agent.batch_size,), NO_PLAN, dtype=torch.long, device=device))
        self.register_buffer("replans", torch.zeros(agent.batch_size, dtype=torch.long, device=device))

    def reset(self, batch_size: int | None = None) -> None:
        """The discrete agent back to ``D`` (:meth:`~pcaif.discrete.DiscreteAgent.reset`), no plan, no replans."""
        self.agent.reset(batch_size)
        self.planned = torch.full((self.agent.batch_size,), NO_PLAN, dtype=torch.long, device=self.planned.device)
        self.replans = torch.zeros_like(self.planned)

    def forward(self, cause: CategoricalCause, log_evidence: torch.Tensor) -> None:
        outcomes = {k: v.to(self.planned.device) for k, v in self.observe().items()}
        out = self.agent.step({**outcomes, self.evidence: log_evidence})
        chosen = out.action[:, 0].long()
        self.replans += ((self.planned != NO_PLAN) & (chosen != self.planned)).long()
        best = self.agent.q_pi.argmax(-1)
        planned = self.agent.policies.actions[best, 1, 0] if self.agent.policies.horizon > 1 else chosen
        self.planned = planned.to(self.planned)
        prior = predicted_outcomes(self.agent.model, self.agent.prior)[self.agent.modalities.index(self.evidence)]
        cause.set_prior(prior / prior.sum(-1, keepdim=True))
