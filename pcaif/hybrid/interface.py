r"""One discrete model over many hybrid levels (``fig:interface``, ``fig:hhm``, "Flexible hierarchies").

The discrete model's state ``s = (s¹, …, s^F)`` generates the cause of every linked hybrid level ``i`` through
its own likelihood ``A⁽ⁱ⁾`` (one outcome modality of the :class:`~pcaif.discrete.DiscreteModel`, whose
outcomes are the level's ``M_i`` intentions): ``p(v⁽ⁱ⁾ | s) = Cat(A⁽ⁱ⁾ s)`` (``eq:disc_gen``). A discrete
step ``τ`` lasts ``period`` continuous steps.

**Continuous side, during step τ.** The discrete model's prior over ``s_τ`` is the policy average
``s_τ = Σ_π q(π) s_{π,τ}`` of its previous step; every linked level gets ``H⁽ⁱ⁾ = A⁽ⁱ⁾ s_τ``, its
evidence ``l⁽ⁱ⁾_τ`` accumulates from 0 over the step, and at the end of each of its own windows

.. math:: v⁽ⁱ⁾_τ = σ(\ln A⁽ⁱ⁾ s_τ + l⁽ⁱ⁾_τ).

This is the exact posterior of ``v⁽ⁱ⁾`` from the prior ``s_τ`` and the level's own evidence:
``p(v = k | l) ∝ Σ_s p(s) A_{ks} e^{l_k} = (A s_τ)_k e^{l_k}``.

**Discrete side, at the end of step τ.** ``l⁽ⁱ⁾_k = \ln p(o⁽ⁱ⁾ | v⁽ⁱ⁾ = k) + c`` is the log-likelihood of the
level's continuous data under intention ``k``, up to a constant ``c`` (Bayesian model reduction gives it
relative to the full model, ``eq:log_ev``; ``c`` does not depend on ``k`` or ``s``). The data depend on ``s``
only through ``v⁽ⁱ⁾``, so

.. math:: p(o⁽ⁱ⁾ | s) = Σ_k p(o⁽ⁱ⁾ | v⁽ⁱ⁾ = k)\, A⁽ⁱ⁾_{ks},\qquad
          \ln p(o⁽ⁱ⁾ | s) = \ln Σ_k A⁽ⁱ⁾_{ks} e^{l⁽ⁱ⁾_k} + c,

and with the levels' data independent given ``s`` (each level's data depend on its own cause),

.. math:: q(s_τ) ∝ s_τ(s)\; Π_i Σ_k A⁽ⁱ⁾_{ks} e^{l⁽ⁱ⁾_{τ,k}}\; Π_{\text{discrete } o} A_o[o, s]:

every ``l⁽ⁱ⁾_τ`` enters once, as the likelihood of an observation through ``A⁽ⁱ⁾`` (a float observation of the
:class:`~pcaif.discrete.DiscreteAgent`), beside the ordinary discrete outcomes (touch, a ball held) from
``observe()``. The agent plans (``q(π)``, ``eq:exp``) from ``q(s_τ)`` at every step (it replans every ``τ``),
predicts ``s_{τ+1} = Σ_π q(π) B_{π} q(s_τ)`` (``DiscreteSettings(next_prior="policies")``), and the next step
starts with ``H⁽ⁱ⁾ = A⁽ⁱ⁾ s_{τ+1}`` and ``l⁽ⁱ⁾ = 0``: the evidence of step ``τ`` reaches step ``τ+1`` only
through ``q(s_τ)``, never again through ``l``. (Adding ``l_τ`` to ``ln A s_{τ+1}`` as well, as a listener that
sets the prior of the window that just ended does, counts it twice when ``A`` is not one-hot.)

The first discrete step (``start``) runs before the first continuous step, from ``D`` and the discrete
outcomes alone; each later one at the end of a period.

**Learning** ``A⁽ⁱ⁾`` **and** ``D`` **from the levels' evidence** (issue 15, item 4). The interface reuses the
discrete agent's Dirichlet learning (``DiscreteSettings(learn_A=True, lr_A=η_A, learn_D=True, lr_D=η_D)`` on a
model built with ``pA``/``pD``); nothing is added to the update rule. At the end of period ``τ`` the linked
modality's outcome is the level's cause posterior, and

.. math:: pA⁽ⁱ⁾ ← pA⁽ⁱ⁾ + η_A\, v⁽ⁱ⁾_τ ⊗ q(s_τ),\qquad v⁽ⁱ⁾_τ = σ(\ln A⁽ⁱ⁾ s_τ + l⁽ⁱ⁾_τ),

with ``A⁽ⁱ⁾`` before the update, the prior ``s_τ`` the period ran under and ``l⁽ⁱ⁾_τ`` accumulated over the
whole period (the ``v`` every window of the level would reach with all of it). Why ``v`` and not the
normalised likelihood ``σ(l)``: ``A`` enters the free energy (``eq:disc_fe``) only as ``−Σ_τ v_τ · E_q[\ln A]
s_τ`` beside ``KL[q(A) ‖ p(A)]``, and the Dirichlet is conjugate to the categorical, so ``q(A) = Dir(pA⁰ +
Σ_τ v_τ ⊗ s_τ)``: the outcome is the ``v_τ`` the paper hands the discrete model (the exact posterior of the
cause from ``s_τ`` and ``l_τ``); ``σ(l)`` would be that posterior under a flat ``A s_τ``. (The product
``v ⊗ q(s)`` is the mean-field estimate of the joint ``p(v, s | l, o)``; it is exact when ``v`` or ``s_τ`` is
certain; see :mod:`pcaif.discrete.learning`.) The discrete outcomes (touch) are learned as one-hot counts
at every discrete step, the linked ones from the second step on (the first has no evidence yet).
``D`` learns once a trial: a trial runs from the first discrete step to :meth:`HybridInterface.end_trial`,
which :meth:`HybridInterface.reset` (and so ``HybridAgent.reset``) calls first;
``pD ← pD + η_D q(s_1 | o_{1:T})``, the first state smoothed over the trial backwards through the policy
averages ``Σ_u p(u) B_u`` that made each prior. The learned counts stay across resets.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import torch
from torch import nn

from ..discrete import NEW_TRIAL, DiscreteAgent, action_marginals, predicted_outcomes
from .levels import HybridLevels

__all__ = ["NO_PLAN", "HybridInterface"]

NO_PLAN = -1  #: "no previous plan" in :attr:`HybridInterface.planned`

#: ``observe() -> {modality: (B,) outcome indices}``: the discrete outcomes of the current step
Observe = Callable[[], Mapping[str, torch.Tensor]]


class HybridInterface(nn.Module):
    """A discrete agent whose linked modalities are the causes of hybrid levels (module docstring).

    Held by :class:`~pcaif.hybrid.HybridAgent` (``interface=``), which calls :meth:`start` before its first
    continuous step, :meth:`advance` after every step and :meth:`step` at the end of each period; its
    state (the discrete agent, ``step_in_period``, ``started``, ``best_policy``, ``planned``, ``replans``) is in
    buffers, so it moves, checkpoints and resets with the hybrid agent. ``replans`` ``(B,)`` counts the discrete
    steps whose chosen controls differ from what the previous step's best policy planned for them (the world did
    not go as predicted); ``planned`` ``(B, F)`` holds that plan (:data:`NO_PLAN` before the first step).

    Args:
        agent: the discrete agent over the factorised model; it must use
            ``DiscreteSettings(next_prior="policies")`` (the prior ``s_τ = Σ_π q(π) s_{π,τ}``) and should
            use ``inference="exact"`` when a linked ``A⁽ⁱ⁾`` depends on several factors (the mean-field
            posterior is exact only for single-factor likelihoods). Its ``learn_A``/``learn_D`` settings
            learn ``A⁽ⁱ⁾`` (and the other modalities' ``A``) and ``D`` from the levels' evidence (module docstring).
        levels: the hybrid levels (for their counts and order).
        links: ``{level name: modality name}``; modality ``m`` has ``O_m = M_i`` outcomes, the intentions.
        period: continuous steps per discrete step.
        observe: the discrete outcomes of the other modalities at each discrete step (``None``: none).

    Raises:
        ValueError: naming the field: an unknown level or modality, a modality linked twice, a modality
            whose outcome count differs from the level's intentions, a batch size that differs, a period
            < 1, or the wrong ``next_prior``.
    """

    def __init__(
        self,
        agent: DiscreteAgent,
        levels: HybridLevels,
        links: Mapping[str, str],
        *,
        period: int,
        observe: Observe | None = None,
    ):
        super().__init__()
        _check_links(agent, levels, links, period)
        self.agent, self.period, self.observe = agent, period, observe
        self.links = dict(links)
        self.level_names = list(levels.names)
        device = agent.model.B_0.device
        linked = torch.tensor([name in links for name in levels.names], device=device)
        self.register_buffer("linked", linked)  # (Lv,) bool
        self.register_buffer("outcome_index", self._outcome_index(agent, levels, links).to(device))  # (Lv, M)
        self.register_buffer("step_in_period", torch.zeros((), dtype=torch.long, device=device))
        self.register_buffer("started", torch.zeros((), dtype=torch.bool, device=device))
        self.register_buffer("best_policy", torch.zeros(agent.batch_size, dtype=torch.long, device=device))
        self._reset_plans(agent.batch_size, device)

    def _reset_plans(self, batch_size: int, device: torch.device) -> None:
        """``planned`` ``(B, F)``: the controls the best policy of the last step meant for the next one (:data:`NO_PLAN`
        before the first); ``replans`` ``(B,)``: the steps whose chosen controls differed from them."""
        self.register_buffer(
            "planned", torch.full((batch_size, self.agent.model.num_factors), NO_PLAN, dtype=torch.long, device=device)
        )
        self.register_buffer("replans", torch.zeros(batch_size, dtype=torch.long, device=device))

    @staticmethod
    def _outcome_index(agent: DiscreteAgent, levels: HybridLevels, links: Mapping[str, str]) -> torch.Tensor:
        """``(Lv, M)`` index into the stacked outcomes ``(ΣO + 1)`` of every modality: level ``i``'s intention
        ``k`` is outcome ``k`` of its modality; padding and unlinked levels point at the extra last entry (0)."""
        num_obs = agent.model.num_obs
        starts = [sum(num_obs[:m]) for m in range(len(num_obs))]
        index = torch.full((levels.count, max(levels.counts)), sum(num_obs), dtype=torch.long)
        for i, name in enumerate(levels.names):
            if name in links:
                m = agent.modalities.index(links[name])
                index[i, : levels.counts[i]] = torch.arange(starts[m], starts[m] + levels.counts[i])
        return index

    # ------------------------------------------------------------------ state
    def reset(self, batch_size: int | None = None) -> None:
        """End the trial (:meth:`end_trial`), then the discrete agent back to ``D``, not started, a new period."""
        self.end_trial()
        self.agent.reset(batch_size)
        self.step_in_period.zero_()
        self.started.zero_()
        self.best_policy = torch.zeros(self.agent.batch_size, dtype=torch.long, device=self.best_policy.device)
        self._reset_plans(self.agent.batch_size, self.best_policy.device)

    def end_trial(self) -> None:
        """With the discrete agent's ``learn_D``: ``pD ← pD + η_D q(s_1 | o_{1:T})`` from the trial so far (its
        first discrete step to now), which is then forgotten; otherwise nothing. ``reset`` calls it; call it
        to learn from the last trial of a run without starting another."""
        self.agent.end_trial()

    def advance(self) -> bool:
        """Count one continuous step; ``True`` when the period is complete (then call :meth:`step`)."""
        self.step_in_period += 1
        return int(self.step_in_period) >= self.period

    # ------------------------------------------------------------------ discrete steps
    def start(self, levels: HybridLevels) -> None:
        """The first discrete step, before any continuous one: ``q(s_1)`` from ``D`` and the discrete outcomes."""
        self._discrete_step(levels, with_evidence=False)
        self.started.fill_(True)

    def step(self, levels: HybridLevels) -> None:
        """End a period: every linked level's ``l⁽ⁱ⁾_τ`` and the discrete outcomes update ``q(s_τ)`` once, the
        agent replans, and the next period starts with ``H⁽ⁱ⁾ = A⁽ⁱ⁾ s_{τ+1}`` and ``l⁽ⁱ⁾ = 0``."""
        self._discrete_step(levels, with_evidence=True)
        self.step_in_period.zero_()

    def _discrete_step(self, levels: HybridLevels, with_evidence: bool) -> None:
        obs = self.observations(levels if with_evidence else None)
        self.agent.step(obs)  # checks the evidence (naming the modality) before anything changes
        self.best_policy = self.agent.q_pi.argmax(-1)
        self._count_replans()
        levels.set_log_priors(self.cause_log_priors(), self.linked)
        levels.restart(self.linked)

    def _count_replans(self) -> None:
        """A replan: the controls chosen now differ from those the previous best policy planned for now."""
        chosen, policies = self.agent.action, self.agent.policies
        changed = (self.planned[:, 0] != NO_PLAN) & (chosen != self.planned).any(-1)
        self.replans = self.replans + changed.long()
        self.planned = policies.actions[self.best_policy, 1] if policies.horizon > 1 else chosen.clone()

    def observations(self, levels: HybridLevels | None) -> dict[str, torch.Tensor]:
        """The discrete agent's observation: ``observe()`` and, with ``levels``, every linked level's ``l⁽ⁱ⁾`` ``(B, M_i)``.

        Raises:
            ValueError: ``observe()`` names an unknown modality or one that a level feeds.
        """
        outcomes = dict(self.observe()) if self.observe is not None else {}
        if NEW_TRIAL in outcomes:
            raise ValueError(
                f"hybrid interface: observe() gave '{NEW_TRIAL}': a trial of a hybrid run ends with interface.end_trial() "
                "or the agent's reset(), between periods (at a discrete step the evidence still belongs to the old trial)"
            )
        fed = set(self.links.values())
        unknown = [k for k in outcomes if k not in self.agent.modalities or k in fed]
        if unknown:
            raise ValueError(
                f"hybrid interface: observe() gave {unknown}, which are not discrete modalities of the agent or are fed by "
                f"a level ({self.links}); modalities: {self.agent.modalities}"
            )
        obs = {k: v.to(self.best_policy.device) for k, v in outcomes.items()}
        if levels is not None:
            for name, modality in self.links.items():
                obs[modality] = levels.evidence_of(name).to(self.agent.model.dtype)
        return obs

    def posteriors(self) -> dict[str, torch.Tensor]:
        """The discrete agent's beliefs of its last step, ``{name: (B, K)}``: ``q(s_τ)`` of every factor
        (``<agent>/state/<factor>``) and ``p(u_f) = Σ_π q(π) [π_{0,f} = u]`` of every control factor
        (``<agent>/control/<factor>``), ``<agent>`` the discrete agent's ``name``."""
        agent = self.agent
        out = {f"{agent.name}/state/{f}": q for f, q in zip(agent.factors, agent.qs, strict=True)}
        controls = action_marginals(agent.q_pi, agent.policies)
        out.update({f"{agent.name}/control/{f}": p for f, p in zip(agent.factors, controls, strict=True)})
        return out

    def cause_log_priors(self) -> torch.Tensor:
        """``ln A⁽ⁱ⁾ s`` ``(B, Lv, M)`` for the agent's next prior ``s`` (``−inf`` on padding and unlinked levels)."""
        outcomes = torch.cat(predicted_outcomes(self.agent.model, self.agent.prior), -1)  # (B, ΣO): every modality's A s
        outcomes = torch.cat([outcomes, torch.zeros_like(outcomes[:, :1])], -1)  # the padding entry
        return outcomes[:, self.outcome_index].log()

    def extra_repr(self) -> str:
        return f"links={self.links}, period={self.period}"


def _check_links(agent: DiscreteAgent, levels: HybridLevels, links: Mapping[str, str], period: int) -> None:
    if not isinstance(period, int) or period < 1:
        raise ValueError(f"hybrid interface: period must be an integer >= 1, got {period!r}")
    if agent.settings.next_prior != "policies":
        raise ValueError(
            "hybrid interface: the discrete agent needs DiscreteSettings(next_prior='policies'): the continuous side's "
            f"prior is s_τ = Σ_π q(π) s_(π,τ), and the discrete posterior must start from the same prior (got {agent.settings.next_prior!r})"
        )
    if agent.batch_size != levels.batch_size:
        raise ValueError(
            f"hybrid interface: the discrete agent has batch size {agent.batch_size}, the levels {levels.batch_size}"
        )
    if not links:
        raise ValueError("hybrid interface: links must name at least one level")
    modalities = list(links.values())
    if len(set(modalities)) != len(modalities):
        raise ValueError(f"hybrid interface: each modality can feed one level, got links {dict(links)}")
    for name, modality in links.items():
        if name not in levels.names:
            raise ValueError(f"hybrid interface: links: unknown level '{name}' (levels: {levels.names})")
        if modality not in agent.modalities:
            raise ValueError(
                f"hybrid interface: links: level '{name}' -> unknown modality '{modality}' (modalities: {agent.modalities})"
            )
        m = agent.modalities.index(modality)
        count, outcomes = levels.counts[levels.level(name)], agent.model.num_obs[m]
        if count != outcomes:
            raise ValueError(
                f"hybrid interface: level '{name}' has {count} intentions but modality '{modality}' (A[{m}], shape "
                f"{tuple(agent.model.A[m].shape)}) has {outcomes} outcomes: A⁽ⁱ⁾ must map the states to the level's intentions"
            )
