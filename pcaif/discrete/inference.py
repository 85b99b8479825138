r"""State inference at the current step: the update after ``eq:disc_fe``, in filtering form.

With the past actions known, the posterior over the current state is policy-independent and follows from
the empirical prior (``D`` at the first step, ``B_u s`` afterwards) and the outcomes:

``ln q(s^f) = ln prior_f + E_{q(s^{\f})}[ln p(o | s)]``

solved by a parallel fixed-point iteration over the factors (every factor updated from the previous
iterate, from a uniform start, as pymdp's ``fpi``). With one factor it is Bayes' rule in one pass; with
several it is the mean-field (factorised) posterior, exact when each modality depends on one factor.
:func:`exact_posterior` is the alternative for small joint spaces: Bayes' rule over the joint state
``q(s) ∝ Π_f prior_f(s^f) p(o | s)`` (``N = Π_f S_f`` entries), then its marginals.

Evidence for a modality is either an outcome index ``(B,)`` (an observation) or a float log-likelihood over
its outcomes ``l (B, O_m)`` (a hybrid unit's accumulated log evidence, ``eq:log_ev``), which enters as
``ln p(l | s) = ln Σ_o A_m[o, s] exp(l_o)``; an index ``o`` is the special case ``l = ln onehot(o)``.
"""

from __future__ import annotations

import string
from collections.abc import Sequence

import torch

from .model import DiscreteModel, log_stable

__all__ = [
    "Evidence",
    "joint",
    "log_likelihood",
    "check_evidence",
    "infer_states",
    "posterior",
    "exact_posterior",
    "free_energy_terms",
    "free_energy_from_log_likelihood",
    "predict_states",
    "predicted_outcomes",
    "outcome_posterior",
    "DEFAULT_ITERATIONS",
]

#: per modality: ``(B,)`` outcome indices, ``(B, O_m)`` float log-evidence, or ``None`` (not observed)
Evidence = Sequence[torch.Tensor | None]
#: fixed-point iterations of the multi-factor update (pymdp's default ``num_iter``)
DEFAULT_ITERATIONS = 16


def joint(qs: Sequence[torch.Tensor]) -> torch.Tensor:
    """Outer product of factor marginals ``(…, S_f)`` → ``(…, N)``, the first factor varying slowest.

    The flattening matches ``A_m.reshape(O_m, N)``, so ``joint(qs) @ A_flatᵀ`` is ``A s`` under mean field.
    """
    out = qs[0]
    for q in qs[1:]:
        out = (out.unsqueeze(-1) * q.unsqueeze(-2)).flatten(-2)
    return out


def _contract(x: torch.Tensor, M: torch.Tensor) -> torch.Tensor:
    """``x (B, *, N)`` against ``M (B_m, K, N)`` → ``(B, *, K)``, with ``B_m ∈ {1, B}``."""
    if M.shape[0] == 1:
        return x @ M[0].transpose(0, 1)
    B, N = x.shape[0], x.shape[-1]
    return (x.reshape(B, -1, N) @ M.transpose(1, 2)).reshape(*x.shape[:-1], M.shape[1])


def log_likelihood(model: DiscreteModel, evidence: Evidence, batch_size: int, check: bool = True) -> torch.Tensor:
    """``ln p(o | s)`` summed over the observed modalities: ``(B, S_1, …, S_F)``.

    Args:
        evidence: one entry per modality (see :data:`Evidence`).
        check: validate the evidence first (:func:`check_evidence`).
    """
    if check:
        check_evidence(model, evidence, batch_size)
    terms = [_modality_log_likelihood(model, m, e, batch_size) for m, e in enumerate(evidence) if e is not None]
    if not terms:
        return torch.zeros(batch_size, *model.num_states, dtype=model.dtype, device=model.B_0.device)
    return terms[0] if len(terms) == 1 else torch.stack(terms).sum(0)


def check_evidence(model: DiscreteModel, evidence: Evidence, batch_size: int) -> None:
    """Raise ``ValueError`` naming the modality unless every entry is ``None``, ``(B,)`` indices in range or
    a ``(B, O_m)`` log-evidence without NaN."""
    if len(evidence) != model.num_modalities:
        raise ValueError(f"evidence: expected {model.num_modalities} modalities, got {len(evidence)}")
    for m, e in enumerate(evidence):
        if e is None:
            continue
        n_out = model.num_obs[m]
        if e.is_floating_point():
            if e.shape != (batch_size, n_out):
                raise ValueError(f"evidence[{m}]: log-evidence must be ({batch_size}, {n_out}), got {tuple(e.shape)}")
            if torch.isnan(e).any():
                raise ValueError(f"evidence[{m}]: log-evidence contains NaN")
        elif e.shape != (batch_size,):
            raise ValueError(f"evidence[{m}]: outcome indices must be ({batch_size},), got {tuple(e.shape)}")
        elif not ((e >= 0) & (e < n_out)).all():
            raise ValueError(f"evidence[{m}]: outcome indices must lie in [0, {n_out}), got {e.min().item()}..{e.max().item()}")


def _modality_log_likelihood(model: DiscreteModel, m: int, e: torch.Tensor, batch_size: int) -> torch.Tensor:
    log_a = model._log_A[m]  # (B_m, O, S…)
    if e.is_floating_point():
        lev = e.to(log_a.dtype).reshape(batch_size, model.num_obs[m], *[1] * model.num_factors)
        return torch.logsumexp(lev + log_a, dim=1)
    e = e.long()
    return log_a[0][e] if log_a.shape[0] == 1 else log_a[torch.arange(batch_size, device=e.device), e]


def _marginal_equation(num_factors: int, f: int) -> str:
    """Einsum contracting a joint ``(B, S…)`` with every factor marginal but ``f``."""
    letters = string.ascii_lowercase[1 : 1 + num_factors]
    others = ",".join("a" + letters[g] for g in range(num_factors) if g != f)
    return f"a{letters},{others}->a{letters[f]}"


def _expect_except(ll: torch.Tensor, qs: Sequence[torch.Tensor], f: int) -> torch.Tensor:
    """``E_{q(s^{\\f})}[ll]``: ``(B, S…)`` → ``(B, S_f)``."""
    others = [q for g, q in enumerate(qs) if g != f]
    return torch.einsum(_marginal_equation(len(qs), f), ll, *others)


def infer_states(
    model: DiscreteModel,
    evidence: Evidence,
    prior: Sequence[torch.Tensor],
    iterations: int = DEFAULT_ITERATIONS,
) -> list[torch.Tensor]:
    """Posterior marginals over the current state, ``F`` tensors ``(B, S_f)`` (see the module docstring).

    Args:
        evidence: per modality an outcome index ``(B,)``, a log-evidence ``(B, O_m)`` or ``None``.
        prior: the empirical prior, ``F`` tensors ``(B, S_f)`` (``D`` at the first step, ``B_u s`` later).
        iterations: fixed-point iterations when ``F > 1``.
    """
    return posterior(log_likelihood(model, evidence, prior[0].shape[0]), prior, iterations)


def posterior(ll: torch.Tensor, prior: Sequence[torch.Tensor], iterations: int = DEFAULT_ITERATIONS) -> list[torch.Tensor]:
    """:func:`infer_states` from the log-likelihood ``ll (B, S_1, …, S_F)`` (:func:`log_likelihood`)."""
    log_prior = [log_stable(p) for p in prior]
    if len(prior) == 1:
        return [torch.softmax(ll + log_prior[0], -1)]
    log_q = [torch.zeros_like(p) for p in log_prior]
    for _ in range(iterations):
        qs = [torch.softmax(lq, -1) for lq in log_q]
        log_q = [_expect_except(ll, qs, f) + log_prior[f] for f in range(len(prior))]
    return [torch.softmax(lq, -1) for lq in log_q]


def exact_posterior(ll: torch.Tensor, prior: Sequence[torch.Tensor]) -> tuple[list[torch.Tensor], torch.Tensor, torch.Tensor]:
    r"""Bayes' rule over the joint state, ``q(s) = σ(ll(s) + Σ_f ln prior_f(s^f))``, and its marginals.

    The factorised prior (``D``, or the prediction from the last step) times the likelihood of all the
    observed modalities, normalised over the ``N = Π_f S_f`` joint states: the exact posterior of one step,
    whatever the modalities depend on (the mean-field :func:`posterior` is exact only when each modality
    depends on one factor). The free energy is then exact too: ``F = KL[q ‖ prior] − E_q[ln p(o|s)] = −ln p(o)``.

    Args:
        ll: ``ln p(o | s)`` ``(B, S_1, …, S_F)`` (:func:`log_likelihood`).
        prior: ``F`` tensors ``(B, S_f)``.

    Returns:
        ``(qs, complexity, inaccuracy)``: the ``F`` marginals ``(B, S_f)`` of the joint posterior,
        ``KL[q(s) ‖ Π_f prior_f]`` ``(B,)`` and ``−E_{q(s)}[ln p(o|s)]`` ``(B,)``.
    """
    log_prior = log_stable(prior[0])
    for p in prior[1:]:  # (B, N): Σ_f ln max(prior_f, EPS), the first factor varying slowest (as joint)
        log_prior = (log_prior.unsqueeze(-1) + log_stable(p).unsqueeze(-2)).flatten(-2)
    flat_ll = ll.flatten(1)  # (B, N)
    log_q = torch.log_softmax(flat_ll + log_prior, -1)
    q = log_q.exp()
    complexity = (q * (log_q - log_prior)).sum(-1)
    inaccuracy = -(q * flat_ll).sum(-1)
    q_joint = q.reshape(ll.shape)
    F = len(prior)
    qs = [q_joint.sum([g + 1 for g in range(F) if g != f]) if F > 1 else q_joint for f in range(F)]
    return qs, complexity, inaccuracy


def free_energy_terms(
    model: DiscreteModel, qs: Sequence[torch.Tensor], prior: Sequence[torch.Tensor], evidence: Evidence
) -> tuple[torch.Tensor, torch.Tensor]:
    """The current step's part of ``eq:disc_fe``: ``F = complexity + inaccuracy``, each ``(B,)``.

    ``complexity = Σ_f KL[q(s^f) ‖ prior_f]``, ``inaccuracy = −E_{q(s)}[ln p(o | s)]``.
    """
    return free_energy_from_log_likelihood(qs, prior, log_likelihood(model, evidence, qs[0].shape[0]))


def free_energy_from_log_likelihood(
    qs: Sequence[torch.Tensor], prior: Sequence[torch.Tensor], ll: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`free_energy_terms` from the log-likelihood ``ll (B, S_1, …, S_F)``."""
    complexity = sum((q * (log_stable(q) - log_stable(p))).sum(-1) for q, p in zip(qs, prior, strict=True))
    return complexity, -(joint(qs) * ll.flatten(1)).sum(-1)


def predict_states(model: DiscreteModel, qs: Sequence[torch.Tensor], action: torch.Tensor) -> list[torch.Tensor]:
    """Empirical prior of the next step ``B_f[:, :, u_f] q(s^f)``: ``F`` tensors ``(B, S_f)``.

    Args:
        action: ``(B, F)`` integer actions.
    """
    out = []
    for f, (bt, q) in enumerate(zip(model._B_T, qs, strict=True)):
        u = action[:, f].long()
        mats = bt[0][u] if bt.shape[0] == 1 else bt[torch.arange(q.shape[0], device=u.device), u]  # (B, S, S)
        out.append((mats @ q.unsqueeze(-1)).squeeze(-1))
    return out


def predicted_outcomes(model: DiscreteModel, qs: Sequence[torch.Tensor]) -> list[torch.Tensor]:
    """``A_m s`` for every modality under the factorised state ``qs``: ``M`` tensors ``(B, O_m)``.

    Hybrid hook: given the (policy-averaged) next state, this is the discrete prediction over a hybrid
    unit's hidden causes, ``v = A s`` (``eq:disc_gen``).
    """
    return list(_contract(joint(qs), model._A_flat).split(model.num_obs, -1))


def outcome_posterior(predicted: torch.Tensor, log_evidence: torch.Tensor) -> torch.Tensor:
    """``v = σ(ln A s + l)``: the predicted outcome distribution ``(B, O)`` combined with log evidence ``(B, O)``.

    The intention prior a discrete level hands to a hybrid unit (section ``sec:dyn_plan``); also the
    posterior over an outcome used as soft counts when ``A`` is learned from log evidence.
    """
    return torch.softmax(log_stable(predicted) + log_evidence, -1)
