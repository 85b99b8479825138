"""Bayesian model reduction and comparison (eq:log_ev, eq:disc_v) against independent oracles, float64.

Oracles:

* conjugate Gaussian evidence: with a pseudo-observation ``o ~ N(x', Π_o⁻¹)`` the full posterior is
  ``P = Π + Π_o``, ``μ' = (Π η' + Π_o o)/P`` and every evidence is a Gaussian in ``o``:
  ``ln p(o|m) = ln N(o; f_m, Π_m⁻¹ + Π_o⁻¹)``, so ``L_m = ln p(o|m) − ln p(o)`` in closed form;
* a 1-D grid: ``L_m = ln ∫ q(x) p(x|m)/p(x) dx`` summed on a fine grid;
* exact Bayes by enumeration: ``p(m | data) ∝ H_m p(data | m)``, with the evidences integrated on a grid.
"""

from __future__ import annotations

import math

import pytest
import torch
from torch.distributions import Normal

from pcaif.hybrid import combine_evidence, model_comparison, reduced_log_evidence, reduced_posterior
from tests.common import EXACT, assert_close

GRID = torch.linspace(-20.0, 20.0, 200_001, dtype=torch.float64)  # a Riemann sum of a Gaussian: exponentially small error
SPACING = 40.0 / 200_000


def normal(mean: float, precision: float) -> Normal:
    """A float64 Gaussian from numbers (plain floats would make float32 parameters)."""
    return Normal(torch.tensor(mean, dtype=torch.float64), torch.tensor(precision, dtype=torch.float64).rsqrt())


def gaussian_problem(gen: torch.Generator, batch: int, models: int, n: int):
    """Prior (η, Π), pseudo-data precision Π_o and data o, reduced means f and precisions Π_m."""
    r = lambda *s: torch.randn(*s, generator=gen, dtype=torch.float64)  # noqa: E731
    u = lambda *s: 0.5 + torch.rand(*s, generator=gen, dtype=torch.float64)  # noqa: E731
    return {"eta": r(batch, n), "pi": u(n), "pi_o": u(n), "o": r(batch, n), "f": r(batch, models, n), "pi_m": u(models, n)}


def conjugate_log_evidence(eta, pi, pi_o, o, f, pi_m):
    """``ln p(o|m) − ln p(o)`` of the conjugate model, summed over the independent entries: ``(B, M)``."""
    full = Normal(eta, (1 / pi + 1 / pi_o).sqrt()).log_prob(o).sum(-1, keepdim=True)
    reduced = Normal(f, (1 / pi_m + 1 / pi_o).sqrt()).log_prob(o.unsqueeze(1)).sum(-1)
    return reduced - full


@pytest.mark.parametrize("equal_precisions", [True, False])
def test_log_evidence_equals_the_conjugate_closed_form(equal_precisions):
    g = torch.Generator().manual_seed(0)
    p = gaussian_problem(g, batch=4, models=3, n=5)
    pi_m = p["pi"].expand(3, 5) if equal_precisions else p["pi_m"]
    post = p["pi"] + p["pi_o"]
    mu = (p["pi"] * p["eta"] + p["pi_o"] * p["o"]) / post
    got = reduced_log_evidence(mu, post, p["eta"], p["pi"], p["f"], None if equal_precisions else pi_m)
    assert_close(got, conjugate_log_evidence(p["eta"], p["pi"], p["pi_o"], p["o"], p["f"], pi_m), EXACT)


def test_reduced_posterior_equals_the_conjugate_posterior():
    g = torch.Generator().manual_seed(1)
    p = gaussian_problem(g, batch=2, models=3, n=4)
    post = p["pi"] + p["pi_o"]
    mu = (p["pi"] * p["eta"] + p["pi_o"] * p["o"]) / post
    mu_m, p_m = reduced_posterior(mu, post, p["eta"], p["pi"], p["f"], p["pi_m"])
    want_p = p["pi_m"] + p["pi_o"]  # the reduced model fitted directly to o
    want_mu = (p["pi_m"] * p["f"] + p["pi_o"] * p["o"].unsqueeze(1)) / want_p
    assert_close(p_m.expand_as(mu_m), want_p.expand_as(mu_m), EXACT)
    assert_close(mu_m, want_mu, EXACT)


def test_log_evidence_is_the_papers_formula_for_equal_precisions():
    """eq:log_ev as printed: ½ (μ'_mᵀP_m μ'_m − f_mᵀΠ f_m − μ'ᵀPμ' + η'ᵀΠη'), μ'_m from the conjugate fit."""
    g = torch.Generator().manual_seed(2)
    p = gaussian_problem(g, batch=3, models=2, n=3)
    post = p["pi"] + p["pi_o"]
    mu = (p["pi"] * p["eta"] + p["pi_o"] * p["o"]) / post
    mu_m = (p["pi"] * p["f"] + p["pi_o"] * p["o"].unsqueeze(1)) / post
    paper = 0.5 * (
        (post * mu_m.square()).sum(-1)
        - (p["pi"] * p["f"].square()).sum(-1)
        - (post * mu.square()).sum(-1, keepdim=True)
        + (p["pi"] * p["eta"].square()).sum(-1, keepdim=True)
    )
    assert_close(reduced_log_evidence(mu, post, p["eta"], p["pi"], p["f"]), paper, EXACT)


@pytest.mark.parametrize(
    "mu, post, eta, pi, f, pi_m",
    [(0.3, 2.5, -0.4, 1.0, 0.9, 1.0), (1.2, 4.0, 0.5, 2.0, -0.7, 0.6), (-0.2, 1.5, 0.1, 1.2, 2.0, 3.0)],
)
def test_log_evidence_equals_a_grid_integral(mu, post, eta, pi, f, pi_m):
    """ln ∫ q(x) p(x|m) / p(x) dx on a 1-D grid, the definition of the reduced free energy."""
    x = GRID
    log_integrand = normal(mu, post).log_prob(x) + normal(f, pi_m).log_prob(x) - normal(eta, pi).log_prob(x)
    want = torch.logsumexp(log_integrand, 0) + math.log(SPACING)
    t = lambda v: torch.tensor([[v]], dtype=torch.float64)  # noqa: E731
    got = reduced_log_evidence(t(mu), post, t(eta), pi, t(f).unsqueeze(1), pi_m)
    assert_close(got, want.view(1, 1), EXACT)


def test_comparison_is_exact_bayes_on_an_enumerable_model():
    """Three hypotheses, a categorical sensor read four times: σ(ln H + l) = joint table normalised."""
    prior = torch.tensor([0.5, 0.3, 0.2], dtype=torch.float64)
    table = torch.tensor([[0.7, 0.2, 0.1], [0.1, 0.6, 0.3], [0.3, 0.3, 0.4]], dtype=torch.float64)  # p(o | m)
    data = [0, 2, 1, 2]
    joint = prior.clone()
    for o in data:  # enumerate: p(m, o_1..o_k) by the product rule
        joint = joint * table[:, o]
    exact = joint / joint.sum()
    evidence = sum(table[:, o].log() for o in data)
    assert_close(model_comparison(prior.log().unsqueeze(0), evidence.unsqueeze(0))[0], exact, EXACT)


def grid_evidence(o: float, pi_o: float, mean: float, pi: float) -> torch.Tensor:
    """``ln ∫ N(o; x, Π_o⁻¹) N(x; mean, Π⁻¹) dx`` on the grid."""
    log_integrand = normal(o, pi_o).log_prob(GRID) + normal(mean, pi).log_prob(GRID)  # N(o; x, ·) = N(x; o, ·)
    return torch.logsumexp(log_integrand, 0) + math.log(SPACING)


def test_reduced_evidence_gives_the_exact_posterior_over_models():
    """Hypotheses m are Gaussian priors x ~ N(f_m, Π_m⁻¹); the data o ~ N(x, Π_o⁻¹). Exact p(m | o) by enumeration
    of m and integration over x; the hybrid answer uses only the full posterior (prior N(η, Π⁻¹)) and BMR."""
    prior = torch.tensor([0.2, 0.5, 0.3], dtype=torch.float64)
    f, pi_m = [-1.0, 0.4, 1.5], [1.0, 2.0, 0.7]
    o, pi_o, eta, pi = 0.9, 3.0, 0.0, 0.5
    exact = prior * torch.stack([grid_evidence(o, pi_o, fm, pm).exp() for fm, pm in zip(f, pi_m, strict=True)])
    exact = exact / exact.sum()
    post = pi + pi_o
    mu = torch.tensor([[(pi * eta + pi_o * o) / post]], dtype=torch.float64)
    evidence = reduced_log_evidence(
        mu,
        post,
        torch.tensor([[eta]], dtype=torch.float64),
        pi,
        torch.tensor(f, dtype=torch.float64).view(1, 3, 1),
        torch.tensor(pi_m, dtype=torch.float64).view(3, 1),
    )
    assert_close(model_comparison(prior.log().unsqueeze(0), evidence)[0], exact, EXACT)


def test_combined_evidence_of_two_units_is_exact_bayes_over_both():
    """Two units see independent data of one shared cause: σ(ln H + l¹ + l²) = p(m | o¹, o²)."""
    prior = torch.tensor([0.6, 0.4], dtype=torch.float64)
    units = [  # (f_m for m = 0, 1), Π_m, o, Π_o, η, Π of each unit
        ((0.5, -0.5), 1.0, 0.3, 2.0, 0.0, 1.0),
        ((2.0, 1.0), 0.5, 1.1, 1.0, 1.5, 0.5),
    ]
    joint = prior.clone()
    evidences = []
    for f, pi_m, o, pi_o, eta, pi in units:
        joint = joint * torch.stack([grid_evidence(o, pi_o, fm, pi_m).exp() for fm in f])
        post = pi + pi_o
        mu = torch.tensor([[(pi * eta + pi_o * o) / post]], dtype=torch.float64)
        fm = torch.tensor(f, dtype=torch.float64).view(1, 2, 1)
        evidences.append(reduced_log_evidence(mu, post, torch.tensor([[eta]], dtype=torch.float64), pi, fm, pi_m))
    exact = joint / joint.sum()
    assert_close(model_comparison(prior.log().unsqueeze(0), combine_evidence(*evidences))[0], exact, EXACT)


def test_batch_equals_loop():
    g = torch.Generator().manual_seed(3)
    p = gaussian_problem(g, batch=5, models=3, n=2)
    post = p["pi"] + p["pi_o"]
    mu = (p["pi"] * p["eta"] + p["pi_o"] * p["o"]) / post
    batched = reduced_log_evidence(mu, post, p["eta"], p["pi"], p["f"], p["pi_m"])
    for b in range(5):
        one = reduced_log_evidence(mu[b : b + 1], post, p["eta"][b : b + 1], p["pi"], p["f"][b : b + 1], p["pi_m"])
        assert_close(batched[b : b + 1], one, EXACT)


def test_bad_shapes_and_empty_input_are_named():
    mu = torch.zeros(2, 3, dtype=torch.float64)
    with pytest.raises(ValueError, match="posterior_precision"):
        reduced_log_evidence(mu, torch.ones(4), mu, 1.0, torch.zeros(2, 2, 3, dtype=torch.float64))
    with pytest.raises(ValueError, match="reduced_precision"):
        reduced_log_evidence(mu, 2.0, mu, 1.0, torch.zeros(2, 2, 3, dtype=torch.float64), torch.ones(3, 3))
    with pytest.raises(ValueError, match="at least one"):
        combine_evidence()
    with pytest.raises(ValueError, match="one \\(B, M\\) shape"):
        combine_evidence(torch.zeros(2, 3), torch.zeros(2, 2))
