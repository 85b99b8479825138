r"""Bayesian model reduction of Gaussian trajectory priors and Bayesian model comparison (``eq:log_ev``, ``eq:disc_v``).

Pure functions of tensors; :class:`~pcaif.hybrid.HybridUnit` and :class:`~pcaif.hybrid.CategoricalCause` call them.
All precisions are diagonal: tensors (or numbers) that broadcast to the state entries ``n``.
"""

from __future__ import annotations

import torch

__all__ = ["reduced_posterior", "reduced_log_evidence", "model_comparison", "combine_evidence"]


def reduced_posterior(
    mu: torch.Tensor,
    posterior_precision: torch.Tensor,
    eta: torch.Tensor,
    prior_precision: torch.Tensor,
    f: torch.Tensor,
    reduced_precision: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor]:
    r"""Posterior of each reduced model from the full one: ``(μ'_{x,m}, P_{x,m})``.

    For Gaussians, replacing the prior ``N(η', Π_x⁻¹)`` by ``N(f_m, Π_{x,m}⁻¹)`` in the posterior
    ``N(μ', P_x⁻¹)`` gives exactly

    .. math:: P_{x,m} = P_x + Π_{x,m} − Π_x,\qquad μ'_{x,m} = P_{x,m}^{-1} (P_x μ' + Π_{x,m} f_m − Π_x η').

    Args:
        mu: full posterior mean ``μ'`` ``(*L, n)``: any leading axes ``L`` (a batch ``(B,)``, or batch and
            levels ``(B, Lv)``: every hybrid level of a hierarchy in one call).
        posterior_precision: ``P_x``, broadcastable to ``(*L, n)``.
        eta: full prior mean ``η'`` ``(*L, n)``.
        prior_precision: ``Π_x``, broadcastable to ``(*L, n)``.
        f: reduced prior means ``f_m`` ``(*L, M, n)``.
        reduced_precision: ``Π_{x,m}``, broadcastable to ``(*L, M, n)``.

    Returns:
        ``μ'_{x,m}`` ``(*L, M, n)`` and ``P_{x,m}`` broadcastable to ``(*L, M, n)``.
    """
    p, pi = _over_models(posterior_precision), _over_models(prior_precision)  # broadcastable to (…, 1, n)
    p_m = p + reduced_precision - pi
    mu_m = (p * mu.unsqueeze(-2) + reduced_precision * f - pi * eta.unsqueeze(-2)) / p_m
    return mu_m, p_m


def _over_models(precision: torch.Tensor) -> torch.Tensor:
    """A precision broadcastable to ``(…, n)`` made broadcastable to ``(…, M, n)``."""
    precision = torch.as_tensor(precision)
    return precision.unsqueeze(-2) if precision.dim() else precision


def reduced_log_evidence(
    mu: torch.Tensor,
    posterior_precision: torch.Tensor | float,
    eta: torch.Tensor,
    prior_precision: torch.Tensor | float,
    f: torch.Tensor,
    reduced_precision: torch.Tensor | float | None = None,
) -> torch.Tensor:
    r"""Log-evidence ``L_m`` of each reduced model relative to the full one (``eq:log_ev``).

    Full prior ``p(x') = N(η', Π_x⁻¹)``, full posterior ``q(x') = N(μ', P_x⁻¹)`` and reduced priors
    ``p(x'|m) = N(f_m, Π_{x,m}⁻¹)`` (``eq:precisions``). Bayesian model reduction gives the change of
    log-evidence without fitting the reduced models:

    .. math::

        L_m = \ln p(o|m) − \ln p(o) = \ln \int q(x') \frac{p(x'|m)}{p(x')} dx'
            = \tfrac12 \ln\frac{|Π_{x,m}|\,|P_x|}{|Π_x|\,|P_{x,m}|}
              + \tfrac12 \big(μ'^T_{x,m} P_{x,m} μ'_{x,m} − f_m^T Π_{x,m} f_m − μ'^T P_x μ' + η'^T Π_x η'\big)

    with ``P_{x,m}``, ``μ'_{x,m}`` from :func:`reduced_posterior`. Derivation: the integrand is
    ``exp`` of a quadratic in ``x'`` with precision ``P_x + Π_{x,m} − Π_x = P_{x,m}`` and linear
    coefficient ``P_x μ' + Π_{x,m} f_m − Π_x η' = P_{x,m} μ'_{x,m}``; completing the square and integrating
    the Gaussian leaves the quadratic remainder and the ratio of normalisers. With ``Π_{x,m} = Π_x``
    (the default) the log-determinant term vanishes and this is ``eq:log_ev`` as printed in the paper.
    The result is exact for Gaussians; it is the Laplace approximation otherwise.

    Args:
        mu: ``μ'`` ``(*L, n)``, with any leading axes ``L``: ``(B,)`` for one unit, ``(B, Lv)`` for the
            ``Lv`` levels of :class:`~pcaif.hybrid.HybridLevels` at once (no loop over levels).
        posterior_precision: ``P_x`` (broadcastable to ``(*L, n)``).
        eta: ``η'`` ``(*L, n)``; prior_precision: ``Π_x`` (broadcastable to ``(*L, n)``).
        f: ``f_m`` ``(*L, M, n)``.
        reduced_precision: ``Π_{x,m}`` broadcastable to ``(*L, M, n)``; ``None`` means ``Π_x`` for every ``m``.

    Returns:
        ``(*L, M)``.
    """
    p = _broadcast(posterior_precision, mu, mu.shape, "posterior_precision")  # (*L, n)
    pi = _broadcast(prior_precision, mu, mu.shape, "prior_precision")  # (*L, n)
    pi_m = (
        pi.unsqueeze(-2).expand(f.shape)
        if reduced_precision is None
        else _broadcast(reduced_precision, mu, f.shape, "reduced_precision")
    )
    mu_m, p_m = reduced_posterior(mu, p, eta, pi, f, pi_m)  # (*L, M, n) each
    log_det = (pi_m.log() + (p.log() - pi.log()).unsqueeze(-2) - p_m.log()).sum(-1)  # (…, M)
    quad_m = (p_m * mu_m.square() - pi_m * f.square()).sum(-1)  # (…, M)
    quad = (p * mu.square() - pi * eta.square()).sum(-1, keepdim=True)  # (…, 1)
    return 0.5 * (log_det + quad_m - quad)


def _broadcast(value, ref: torch.Tensor, shape, field: str) -> torch.Tensor:
    value = torch.as_tensor(value, dtype=ref.dtype, device=ref.device)
    try:
        return torch.broadcast_to(value, shape)
    except RuntimeError:
        raise ValueError(f"{field} of shape {tuple(value.shape)} does not broadcast to {tuple(shape)}") from None


def model_comparison(log_prior: torch.Tensor, log_evidence: torch.Tensor) -> torch.Tensor:
    r"""Bayesian model comparison ``v = σ(−E) = σ(ln H_v + l)`` (``eq:disc_v``).

    Args:
        log_prior: ``ln H_v`` ``(B, M)`` (entries may be ``−inf`` for impossible models).
        log_evidence: accumulated ``l`` ``(B, M)``.

    Returns:
        posterior probabilities ``v`` ``(B, M)``.
    """
    return torch.softmax(log_prior + log_evidence, dim=-1)


def combine_evidence(*log_evidences: torch.Tensor) -> torch.Tensor:
    """Evidence of several hybrid units for one shared cause: the log-evidences add, ``l = Σ_i l⁽ⁱ⁾`` ``(B, M)``.

    Independent data given the cause multiply their likelihoods, so ``σ(ln H_v + Σ_i l⁽ⁱ⁾)`` is the
    posterior after all of them.
    """
    if not log_evidences:
        raise ValueError("combine_evidence: give at least one (B, M) log-evidence")
    shapes = {tuple(e.shape) for e in log_evidences}
    if len(shapes) > 1:
        raise ValueError(f"combine_evidence: log-evidences must share one (B, M) shape, got {sorted(shapes)}")
    return torch.stack(log_evidences).sum(0)
