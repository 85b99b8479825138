"""The discrete active-inference agent: state inference, policy inference and action, one call a step.

It speaks the control loop's protocol (:func:`pcaif.rollout`): ``step(obs)`` returns a
:class:`~pcaif.StepOutput` whose free energy is the current step's part of ``eq:disc_fe``, ``beliefs()``
gives ``{name: (tensor, None)}`` for the :class:`~pcaif.Recorder`, and ``units`` is empty (it has no
continuous units, so the TensorBoard sink logs no hidden causes).
"""

from __future__ import annotations

import dataclasses
import numbers
from collections.abc import Mapping, Sequence

import torch
from torch import nn

from ..core.agent import StepOutput
from .action import ACTION_MODES, first_actions, select_action
from .efe import policy_tree
from .inference import DEFAULT_ITERATIONS, check_evidence, outcome_posterior, predicted_outcomes
from .learning import dirichlet_mean, likelihood_counts, prior_counts, smooth
from .model import DiscreteModel
from .policies import Policies
from .step import StepResult, infer_and_plan

__all__ = ["DiscreteAgent", "DiscreteSettings", "NEW_TRIAL"]

#: observation key (``(B,)`` bool) that marks the first step of a trial: the prior goes back to ``D``
NEW_TRIAL = "new_trial"


@dataclasses.dataclass
class DiscreteSettings:
    """How the agent infers, plans, acts and learns.

    Attributes:
        gamma: policy precision ``γ`` in ``q(π) = σ(−γ G + ln E)``.
        action_selection: ``"deterministic"`` (argmax of the action marginal) or ``"stochastic"``.
        action_precision: ``α`` of stochastic selection (samples ``∝ p(u)^α``).
        iterations: fixed-point iterations of the multi-factor state update.
        learn_A: accumulate Dirichlet counts ``pA`` every step (the model must have ``pA``):
            ``pA_m += η_A o_m ⊗ q(s)``, ``o_m`` one-hot for an index, ``σ(ln A_m s + l)`` for a log evidence
            (:mod:`pcaif.discrete.learning`).
        learn_D: accumulate ``pD`` at the end of every trial (the model must have ``pD``).
        lr_A: learning rate ``η_A`` of ``pA``. lr_D: learning rate ``η_D`` of ``pD``. Finite and ``>= 0``: the
            weight of one step's (one trial's) counts against the prior concentration ``Σ pA`` (``Σ pD``).
        inference: how the posterior over the current state is found: ``"mean_field"`` (the factorised
            fixed point, :func:`~pcaif.discrete.inference.posterior`) or ``"exact"`` (Bayes' rule over the
            joint state, then its marginals: :func:`~pcaif.discrete.inference.exact_posterior`; ``Π_f S_f``
            entries a step, for small models whose modalities depend on several factors).
        next_prior: the empirical prior of the next step: ``"action"``, ``B_u q(s_τ)`` for the chosen action
            ``u``, or ``"policies"``, the Bayesian model average ``Σ_π q(π) s_{π,τ+1}`` (:attr:`~DiscreteAgent.next_state`),
            the state a hybrid interface predicts its causes from (``v = A s``), so that the discrete
            posterior and the continuous side start from the same prior.
    """

    gamma: float = 1.0
    action_selection: str = "deterministic"
    action_precision: float = 1.0
    iterations: int = DEFAULT_ITERATIONS
    learn_A: bool = False
    learn_D: bool = False
    lr_A: float = 1.0
    lr_D: float = 1.0
    inference: str = "mean_field"
    next_prior: str = "action"


INFERENCE_MODES = ("mean_field", "exact")
NEXT_PRIORS = ("action", "policies")


class DiscreteAgent(nn.Module):
    """A batch of ``B`` POMDP agents sharing (or each holding) a :class:`DiscreteModel`.

    One :meth:`step`: evidence from the observations → posterior over the current state (filtering form
    of the update after ``eq:disc_fe``) → risk and ambiguity of every policy (``eq:exp``) →
    ``q(π) = σ(−γ G + ln E)`` → action from the marginal over policies → empirical prior of the next step
    ``B_u s``. With ``learn_A``/``learn_D`` the Dirichlet counts grow and ``A``/``D`` follow.

    Args:
        model: the generative model.
        policies: the candidate policies and their habits ``E``.
        modalities: the observation key of every outcome modality (``M`` names). An observation is a
            ``(B,)`` integer outcome or a ``(B, O_m)`` float log-evidence; a missing key = not observed.
        factors: names of the state factors (for logs); default ``factor0, …``.
        settings: :class:`DiscreteSettings`.
        batch_size: ``B``.
        seed: seed of the agent's generator (stochastic action selection). The generator stays on the CPU
            when the agent moves (its state is in ``state_dict`` and loads on any device); actions are
            drawn there from the marginals and moved back (:func:`~pcaif.discrete.select_action`).
        name: prefix of the free-energy terms (``<name>/complexity``, ``<name>/inaccuracy``).

    With ``learn_A``/``learn_D`` the model's counts are made per agent (``(B, …)``, in place) and keep
    what was learned across :meth:`reset`.

    Hybrid hooks: :meth:`predicted_outcomes` gives ``A s`` for the next (policy-averaged) or current
    state, the prediction a hybrid unit turns into its intention prior ``σ(ln A s + l)``
    (:func:`~pcaif.discrete.outcome_posterior`); a float ``(B, O_m)`` observation is taken as the
    accumulated log evidence ``l`` of that modality in the state update.
    """

    def __init__(
        self,
        model: DiscreteModel,
        policies: Policies,
        modalities: Sequence[str],
        *,
        factors: Sequence[str] | None = None,
        settings: DiscreteSettings | None = None,
        batch_size: int = 1,
        seed: int = 0,
        name: str = "discrete",
    ):
        super().__init__()
        self.settings = settings or DiscreteSettings()
        _check_compatible(model, policies, modalities, self.settings, batch_size)
        self.model, self.policies, self.name = model, policies, name
        self.modalities = list(modalities)
        self.factors = list(factors) if factors is not None else [f"factor{f}" for f in range(model.num_factors)]
        self.units = nn.ModuleDict()  # no continuous units: the TensorBoard sink logs no causes
        self.generator = torch.Generator()  # on the CPU, whatever the model's device (see select_action)
        self.seed = seed
        self._tree = None
        self._per_agent_counts(batch_size)
        self.reset(batch_size)

    # ------------------------------------------------------------------ state
    @property
    def batch_size(self) -> int:
        return self.q_pi.shape[0]

    def _per_agent_counts(self, batch_size: int) -> None:
        """Learned parameters are per agent: expand shared ``pA``/``pD`` to the batch."""
        m = self.model
        if self.settings.learn_A:
            pA = [p.expand(batch_size, *p.shape[1:]).clone() for p in m.pA]
            m.set_A([dirichlet_mean(p) for p in pA], pA)
        if self.settings.learn_D:
            pD = [p.expand(batch_size, *p.shape[1:]).clone() for p in m.pD]
            m.set_D([dirichlet_mean(p) for p in pD], pD)

    def _put(self, **tensors: torch.Tensor) -> None:
        """Replace registered buffers (the per-step fast path of ``setattr``; the names already exist)."""
        self._buffers.update(tensors)

    def _split(self, name: str) -> list[torch.Tensor]:
        return list(self._buffers[name].split(self.model.num_states, -1))

    @property
    def qs(self) -> list[torch.Tensor]:
        """Posterior marginals over the current state, ``F`` tensors ``(B, S_f)``."""
        return self._split("states")

    @property
    def prior(self) -> list[torch.Tensor]:
        """Empirical prior of the next state inference, ``F`` tensors ``(B, S_f)``."""
        return self._split("prior_states")

    @property
    def next_state(self) -> list[torch.Tensor]:
        """Marginal predicted next state ``Σ_π q(π) s_{π,τ+1}``, ``F`` tensors ``(B, S_f)``."""
        return self._split("next_states")

    def reset(self, batch_size: int | None = None) -> None:
        """Beliefs to ``D``, ``q(π)`` to the habits, the generator to ``seed``, the trial history emptied.

        Buffers (all in ``state_dict``): ``states``, ``prior_states``, ``next_states`` ``(B, ΣS_f)`` (the
        factor marginals side by side), ``q_pi`` and ``G`` ``(B, P)``, ``action`` ``(B, F)``.
        """
        B = self.batch_size if batch_size is None else batch_size
        D = torch.cat([d.expand(B, -1) for d in self.model.D], -1)
        for name in ("states", "prior_states", "next_states"):
            self.register_buffer(name, D.clone())
        P = self.policies.num_policies
        self.register_buffer("q_pi", self.policies.habits.to(D).expand(B, P).clone())
        self.register_buffer("G", torch.zeros(B, P, dtype=D.dtype, device=D.device))
        self.register_buffer("action", torch.zeros(B, self.model.num_factors, dtype=torch.long, device=D.device))
        self.t = 0
        self.generator.manual_seed(self.seed)
        self._history: list[tuple[list[torch.Tensor], torch.Tensor]] = []  # (q(s_t) per factor, transition weights)

    def get_extra_state(self) -> dict:
        return {
            "t": self.t,
            "generator": self.generator.get_state(),
            "history": [([q.clone() for q in qs], a.clone()) for qs, a in self._history],
        }

    def set_extra_state(self, state: dict) -> None:
        self.t = state["t"]
        self.generator.set_state(state["generator"].cpu())
        self._tree = None  # rebuilt from the loaded model on the next step
        self._history = [([q.clone() for q in qs], self._as_weights(w)) for qs, w in state["history"]]

    def _as_weights(self, w: torch.Tensor) -> torch.Tensor:
        """A history entry's transition weights; a checkpoint from before they were stored holds the chosen actions."""
        return w.clone() if w.is_floating_point() else _one_hot_actions(w, self.model.num_controls, self.model.dtype)

    def _apply(self, fn, recurse=True):
        self._tree = None  # the policy tree and one-hot actions are rebuilt from the moved model on the next step
        return super()._apply(fn, recurse)

    def compile_update(self, **compile_kwargs) -> DiscreteAgent:
        """Use a ``torch.compile``-d :func:`~pcaif.discrete.step.infer_and_plan` from now on.

        The same computation; the first steps pay the compilation (seconds), later ones save the eager
        per-operation overhead, which dominates at small batch sizes.
        """
        self._infer_and_plan = torch.compile(infer_and_plan, **compile_kwargs)
        return self

    _infer_and_plan = staticmethod(infer_and_plan)

    # ------------------------------------------------------------------ the step
    def evidence(self, obs: Mapping[str, torch.Tensor]) -> list[torch.Tensor | None]:
        """Per modality the observation under its key (outcome index or log-evidence) or ``None``, checked."""
        out = [obs.get(key) for key in self.modalities]
        check_evidence(self.model, out, self.batch_size)
        return out

    def step(self, obs: Mapping[str, torch.Tensor]) -> StepOutput:
        """One perception–planning–action cycle; returns ``(F (B,), terms, action (B, F) as floats)``.

        ``A`` (with ``learn_A``) is updated after planning, so the new counts act from the next step.
        """
        evidence = self.evidence(obs)
        if obs.get(NEW_TRIAL) is not None:
            self._start_trials(obs[NEW_TRIAL].bool())
        prior = self.prior
        r = self._infer(prior, evidence)
        s = self.settings
        action = select_action(r.marginals, s.action_selection, s.action_precision, self.generator)
        if s.learn_A:
            self._learn_A(evidence, prior, r.qs)
        self._store(r, action)
        terms = {f"{self.name}/complexity": r.complexity, f"{self.name}/inaccuracy": r.inaccuracy}
        return StepOutput(r.complexity + r.inaccuracy, terms, action.to(r.q_pi.dtype))

    def infer(self, prior: Sequence[torch.Tensor], evidence: Sequence[torch.Tensor | None]) -> StepResult:
        """States, ``G``, ``q(π)`` and action marginals from ``prior`` and ``evidence`` (checked); changes nothing."""
        check_evidence(self.model, evidence, self.batch_size)
        return self._infer(prior, evidence)

    def _infer(self, prior: Sequence[torch.Tensor], evidence: Sequence[torch.Tensor | None]) -> StepResult:
        """:meth:`infer` for evidence already checked (by :meth:`evidence`)."""
        if self._tree is None:
            self._tree = policy_tree(self.model, self.policies)
            self._onehots = first_actions(self.policies, self.model.dtype)
        s = self.settings
        exact = s.inference == "exact"
        return self._infer_and_plan(
            self.model, self.policies, prior, evidence, s.gamma, s.iterations, self._tree, self._onehots, exact
        )

    def _store(self, r: StepResult, action: torch.Tensor) -> None:
        if self.settings.next_prior == "policies":
            prior = torch.cat(r.next_state, -1)
        else:
            rows = torch.arange(action.shape[0], device=action.device)
            prior = torch.cat([p[rows, u] for p, u in zip(r.priors_by_action, action.T, strict=True)], -1)
        self._put(states=torch.cat(r.qs, -1), prior_states=prior, next_states=torch.cat(r.next_state, -1))
        self._put(q_pi=r.q_pi, G=r.evaluation.G, action=action)
        self.t += 1
        if self.settings.learn_D:
            self._history.append(([q.clone() for q in r.qs], self._transition_weights(r, action)))

    def _transition_weights(self, r: StepResult, action: torch.Tensor) -> torch.Tensor:
        """``(B, ΣU_f)``: per factor the weight of each ``B_u`` in the transition from this step's state to the next
        prior: the action marginals under ``next_prior="policies"`` (``Σ_π q(π) B_{π,f} = Σ_u p(u_f) B_{f,u}``), the
        chosen action (one-hot) under ``"action"``. The smoothing of ``D``'s evidence runs backwards through them."""
        if self.settings.next_prior == "policies":
            return torch.cat(r.marginals, -1)
        return _one_hot_actions(action, self.model.num_controls, r.q_pi.dtype)

    # ------------------------------------------------------------------ trials and learning
    def _start_trials(self, new: torch.Tensor) -> None:
        """Prior ← ``D`` where a trial starts (after learning ``D`` from the trial that ended)."""
        if not new.any():
            return
        if self.settings.learn_D and self._history:
            if not new.all():
                raise ValueError("learn_D needs trials that start at the same step for the whole batch")
            self.end_trial()
        D = torch.cat([d.expand(new.shape[0], -1) for d in self.model.D], -1)
        self._put(prior_states=torch.where(new.unsqueeze(-1), D, self.prior_states))

    def end_trial(self) -> None:
        """Learn ``D`` from the first state of the trial just ended, smoothed over the trial; forget the trial.

        ``pD_f ← pD_f + η_D q(s_1^f | o_{1:T})``: the filtered posteriors of the trial are smoothed backwards
        through the transitions that made each next prior (the chosen action's ``B_u``, or with
        ``next_prior="policies"`` the policy average ``Σ_u p(u) B_u``), so the smoother inverts the same
        forward model as the filter. Nothing happens without ``learn_D`` or before a first step.
        """
        if self.settings.learn_D and self._history:
            first = []
            weights = [w.split(self.model.num_controls, -1) for _, w in self._history[:-1]]
            for f, bt in enumerate(self.model._B_T):
                filtered = [qs[f] for qs, _ in self._history]
                mats = [_mixed(bt, w[f]) for w in weights]
                first.append(smooth(filtered, mats)[0])
            pD = prior_counts(self.model.pD, first, self.settings.lr_D)
            self.model.set_D([dirichlet_mean(p) for p in pD], pD)
        self._history = []

    def _learn_A(self, evidence, prior, qs) -> None:
        predicted = predicted_outcomes(self.model, prior)
        outcomes = [_outcome_distribution(e, p) for e, p in zip(evidence, predicted, strict=True)]
        pA = likelihood_counts(self.model.pA, outcomes, qs, self.settings.lr_A)
        self.model.set_A([dirichlet_mean(p) for p in pA], pA)

    # ------------------------------------------------------------------ read-outs
    def predicted_outcomes(self, next_step: bool = True) -> list[torch.Tensor]:
        """``A_m s`` per modality, ``(B, O_m)``: for the policy-averaged next state, or the current posterior."""
        return predicted_outcomes(self.model, self.next_state if next_step else self.qs)

    def beliefs(self) -> dict[str, tuple[torch.Tensor, None]]:
        """``{"states", "next_states": (B, ΣS_f) concatenated marginals, "policies": q(π) (B, P),
        "expected_free_energy": G (B, P)}``, each as ``(tensor, None)`` for the :class:`~pcaif.Recorder`."""
        return {
            "states": (self.states, None),
            "next_states": (self.next_states, None),
            "policies": (self.q_pi, None),
            "expected_free_energy": (self.G, None),
        }


def _mixed(bt: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """Transition matrices ``Σ_u w_u B_u`` ``(B, S, S)`` from ``bt (B_m, U, S, S)`` and weights ``(B, U)``
    (one-hot weights pick the chosen action's ``B_u`` exactly)."""
    return (weights[:, :, None, None] * bt).sum(1)


def _one_hot_actions(action: torch.Tensor, num_controls: Sequence[int], dtype: torch.dtype) -> torch.Tensor:
    """The chosen actions ``(B, F)`` as concatenated one-hot weights ``(B, ΣU_f)``."""
    hot = [torch.nn.functional.one_hot(action[:, f].long(), u) for f, u in enumerate(num_controls)]
    return torch.cat(hot, -1).to(dtype)


def _outcome_distribution(e: torch.Tensor | None, predicted: torch.Tensor) -> torch.Tensor | None:
    """One-hot of an observed outcome, or ``σ(ln A s + l)`` for log evidence; ``None`` if unobserved."""
    if e is None:
        return None
    if e.is_floating_point():
        return outcome_posterior(predicted, e.to(predicted))
    return torch.nn.functional.one_hot(e.long(), predicted.shape[-1]).to(predicted)


def _check_compatible(model: DiscreteModel, policies: Policies, modalities, settings: DiscreteSettings, batch_size: int) -> None:
    if policies.num_controls != model.num_controls:
        raise ValueError(f"policies: controls {policies.num_controls} differ from the model's {model.num_controls}")
    if len(modalities) != model.num_modalities:
        raise ValueError(f"modalities: expected {model.num_modalities} names, got {list(modalities)}")
    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    if settings.action_selection not in ACTION_MODES:
        raise ValueError(f"action_selection must be one of {ACTION_MODES}, got {settings.action_selection!r}")
    if settings.inference not in INFERENCE_MODES:
        raise ValueError(f"inference must be one of {INFERENCE_MODES}, got {settings.inference!r}")
    if settings.next_prior not in NEXT_PRIORS:
        raise ValueError(f"next_prior must be one of {NEXT_PRIORS}, got {settings.next_prior!r}")
    for field in ("lr_A", "lr_D"):
        lr = getattr(settings, field)
        if isinstance(lr, bool) or not isinstance(lr, numbers.Real) or not lr >= 0 or lr == float("inf"):
            raise ValueError(f"{field} must be a finite number >= 0 (the weight of one step's Dirichlet counts), got {lr!r}")
    if settings.learn_A and model.pA is None:
        raise ValueError("learn_A needs a model built with pA (Dirichlet counts over A)")
    if settings.learn_D and model.pD is None:
        raise ValueError("learn_D needs a model built with pD (Dirichlet counts over D)")
    tensors = {f"{name}[{i}]": t for name in ("A", "B", "C", "D") for i, t in enumerate(getattr(model, name))}
    tensors["habits E"] = policies.habits
    wrong = [f"{key} has batch size {t.shape[0]}" for key, t in tensors.items() if t.shape[0] not in (1, batch_size)]
    if wrong:
        raise ValueError(f"batch_size {batch_size}: {', '.join(wrong)} (model tensors and habits must have 1 or batch_size)")
