"""The autograd belief updates equal the paper's hand-derived closed forms.

Every expectation is written out from the equations of *Dynamic planning in hierarchical active
inference* (Section "Modeling affordances") with analytic Jacobians, in float64, on seeded random
inputs; nothing is computed by the library's own update code. Oracles:

* ``test_hidden_update_two_orders``        -- ``eq:pred_error`` + ``eq:hidden_update`` (with ``eq:rho_dyn``
  or a nonlinear ``f``).
* ``test_cause_update_attractor``          -- ``eq:attr`` + ``eq:v_update`` (and ``eq:hidden_update`` for
  the states), committed through ``Agent.step``.
* ``test_factorised_entities_update``      -- the 0th-order update with factorised entities (the equation
  before ``eq:eps_x``), ``eq:intention``, ``eq:intention_dyn``, ``eq:eps_x``, and ``eq:v_update`` with
  ``∂_v f = [W_m x + b_m − x]_m``.
* ``test_motor_update``                    -- ``eq:motor``: ``a − Δt_a (∂o/∂a)ᵀ Π_o ε_o``.
* ``test_generalised_coordinates_three_orders`` -- ``D μ̃ − ∂F/∂μ̃`` for ``F = ½ Σ_k εₖᵀ Πₖ εₖ`` with
  ``εₖ = μ⁽ᵏ⁺¹⁾ − A μ⁽ᵏ⁾`` (linear ``f``), plus a likelihood on order 0.
* ``test_gaussian_energy_by_hand`` / ``test_free_energy_terms_by_hand`` -- ``½ εᵀΠε − ½ log|Π|``.
* ``test_free_energy_gradcheck``           -- finite differences (``torch.autograd.gradcheck``).
* ``test_learnable_precision_gradient`` / ``test_learnable_likelihood_precision_in_agent`` --
  ``∂E/∂λ = ½ π ε² − ½`` per entry for ``Π = exp(λ)`` (summed over the entries and batch sharing ``λ``).
"""

from __future__ import annotations

import pytest
import torch

from pcaif import Agent, Attractor, Intentions, Likelihood, LinearActionMap, Precision, Prior, Unit, gaussian_energy
from tests.common import EXACT, GRADCHECK, assert_close

F64 = torch.float64


pytestmark = pytest.mark.usefixtures("float64_default")


# ----------------------------------------------------------------------------- helpers
def randn(gen: torch.Generator, *shape: int, scale: float = 1.0) -> torch.Tensor:
    return scale * torch.randn(shape, generator=gen, dtype=F64)


def positive(gen: torch.Generator, *shape: int) -> torch.Tensor:
    """Random precisions in [0.5, 2)."""
    return 0.5 + 1.5 * torch.rand(shape, generator=gen, dtype=F64)


def tanh_vjp(x: torch.Tensor, A: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """``∂gᵀ w`` for ``g(x) = tanh(x A)``: ``∂g/∂x[o, i] = (1 − tanh²(xA)_o) A[i, o]``."""
    return ((1 - torch.tanh(x @ A) ** 2) * w) @ A.T


def planar_fk(theta: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
    """Hand position of a planar arm: ``(Σ_j L_j cos φ_j, Σ_j L_j sin φ_j)``, ``φ_j = Σ_{i≤j} θ_i``."""
    phi = theta.cumsum(-1)
    return torch.stack([(lengths * phi.cos()).sum(-1), (lengths * phi.sin()).sum(-1)], -1)


def planar_fk_vjp(theta: torch.Tensor, lengths: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """``∂pᵀ w``: ``∂p_x/∂θ_i = −Σ_{j≥i} L_j sin φ_j`` and ``∂p_y/∂θ_i = Σ_{j≥i} L_j cos φ_j``."""
    phi = theta.cumsum(-1)

    def tail_sum(t):
        return t.flip(-1).cumsum(-1).flip(-1)

    return -w[:, :1] * tail_sum(lengths * phi.sin()) + w[:, 1:] * tail_sum(lengths * phi.cos())


def energy_by_hand(eps: torch.Tensor, pi: torch.Tensor) -> torch.Tensor:
    """``½ εᵀΠε − ½ log|Π|`` per batch element for a diagonal ``Π`` broadcast to ``eps[0]``."""
    pi = pi * torch.ones_like(eps[0])
    quad = 0.5 * torch.stack([(pi * e * e).sum() for e in eps])
    return quad - 0.5 * torch.log(pi).sum()


# ----------------------------------------------------------------------------- eq:hidden_update
@pytest.mark.parametrize("dynamics_kind", ["rho_attractor", "nonlinear"])
def test_hidden_update_two_orders(dynamics_kind):
    gen = torch.Generator().manual_seed(101)
    B, n, o, dt = 4, 3, 2, 0.1
    A = randn(gen, n, o)
    mu = randn(gen, B, 2, n)
    obs, eta = randn(gen, B, o), randn(gen, B, n)
    pi_eta, pi_o, pi_x = positive(gen, n), positive(gen, o), positive(gen, n)
    if dynamics_kind == "rho_attractor":  # eq:rho_dyn, ∂f/∂x = −I
        rho = randn(gen, n)
        dynamics = Attractor(target=rho)
        f = lambda x: rho - x  # noqa: E731
        f_vjp = lambda x, w: -w  # noqa: E731
    else:
        C = randn(gen, n, n)
        dynamics = lambda x, v: torch.tanh(x @ C)  # noqa: E731
        f = lambda x: torch.tanh(x @ C)  # noqa: E731
        f_vjp = lambda x, w: tanh_vjp(x, C, w)  # noqa: E731

    unit = Unit(
        "u",
        (n,),
        orders=2,
        dynamics=dynamics,
        dynamics_precision=Precision(pi_x),
        likelihoods={"p": Likelihood(lambda x, v: torch.tanh(x @ A), Precision(pi_o))},
        prior_x=Prior(Precision(pi_eta)),  # mean read from the inputs
        batch_size=B,
    )
    agent = Agent([unit], dt=dt)
    unit.mu_x = mu.clone()  # after Agent(), which resets the units
    new_beliefs, new_action, _, _ = agent.update({"u": {"p": obs.unsqueeze(1), "eta_x": eta}})

    x, x1 = mu[:, 0], mu[:, 1]
    eps_eta = x - eta
    eps_o = obs - torch.tanh(x @ A)
    eps_x = x1 - f(x)
    dx = x1 - pi_eta * eps_eta + tanh_vjp(x, A, pi_o * eps_o) + f_vjp(x, pi_x * eps_x)
    dx1 = -pi_x * eps_x
    expected = torch.stack([x + dt * dx, x1 + dt * dx1], 1)

    new_x, new_v = new_beliefs["u"]
    assert new_v is None and new_action is None
    assert_close(new_x, expected, EXACT, "eq:hidden_update")
    assert_close(unit.mu_x, mu, EXACT, "Agent.update must not change the unit")


# ----------------------------------------------------------------------------- eq:v_update
def test_cause_update_attractor():
    gen = torch.Generator().manual_seed(202)
    B, n, o, dt = 5, 3, 4, 0.05
    A = randn(gen, n, o)
    mu_x, mu_v = randn(gen, B, 2, n), randn(gen, B, 1, n)
    obs_p, obs_v = randn(gen, B, o), randn(gen, B, n)
    eta_v = randn(gen, n)  # a fixed prior mean, shared by the batch
    pi_p, pi_v, pi_eta_v, pi_x = positive(gen, o), positive(gen, n), positive(gen, n), positive(gen, n)

    unit = Unit(
        "u",
        (n,),
        orders=2,
        dynamics=Attractor(),  # eq:attr: f = v − x
        dynamics_precision=Precision(pi_x),
        likelihoods={
            "p": Likelihood(lambda x, v: torch.tanh(x @ A), Precision(pi_p)),
            "v": Likelihood(lambda x, v: v[:, 0], Precision(pi_v)),  # g_v = identity on the cause
        },
        prior_v=Prior(Precision(pi_eta_v), mean=eta_v),
        cause_shape=(n,),
        batch_size=B,
    )
    agent = Agent([unit], dt=dt)
    unit.mu_x, unit.mu_v = mu_x.clone(), mu_v.clone()
    agent.step(inputs={"u": {"p": obs_p.unsqueeze(1), "v": obs_v.unsqueeze(1)}})

    x, x1, v = mu_x[:, 0], mu_x[:, 1], mu_v[:, 0]
    eps_p = obs_p - torch.tanh(x @ A)
    eps_ov = obs_v - v
    eps_eta_v = v - eta_v
    eps_x = x1 - (v - x)
    # ∂_v g_v = I, ∂_v f = I, ∂_x f = −I
    dv = -pi_eta_v * eps_eta_v + pi_v * eps_ov + pi_x * eps_x
    dx = x1 + tanh_vjp(x, A, pi_p * eps_p) - pi_x * eps_x
    dx1 = -pi_x * eps_x

    assert_close(unit.mu_v, (v + dt * dv).unsqueeze(1), EXACT, "eq:v_update")
    assert_close(unit.mu_x, torch.stack([x + dt * dx, x1 + dt * dx1], 1), EXACT, "eq:hidden_update with causes")


# ----------------------------------------------------------------------------- factorised entities
def factorised_problem(seed: int):
    """The affordance unit of Fig. ``fig:affordances``: entities ``x = [x_0, …, x_N]`` of ``J`` joints.

    Proprioception observes ``x_0``; a visual likelihood per object ``n ≥ 1`` observes the hand
    position ``planar_fk(x_n)``; the dynamics are ``M`` intentions ``Σ_m v_m (W_m x + b_m − x)``.
    """
    gen = torch.Generator().manual_seed(seed)
    B, N, J, M, dt = 3, 2, 3, 2, 0.1
    n = (N + 1) * J
    p = {
        "N": N,
        "dt": dt,
        "W": randn(gen, M, n, n, scale=0.3),
        "b": randn(gen, M, n),
        "lengths": positive(gen, J),
        "mu_x": randn(gen, B, 2, N + 1, J),
        "mu_v": positive(gen, B, 1, M),
        "obs_p": randn(gen, B, J),
        "obs_v": [randn(gen, B, 2) for _ in range(N)],
        "eta_x": randn(gen, B, N + 1, J),
        "eta_v": randn(gen, B, M),
        "pi_p": positive(gen, J),
        "pi_v": [positive(gen) for _ in range(N)],  # scalar precisions
        "pi_eta_x": positive(gen, N + 1, J),
        "pi_eta_v": positive(gen, M),
        "pi_x": positive(gen, N + 1, J),
    }
    likelihoods = {"p": Likelihood(lambda x, v: x[:, 0], Precision(p["pi_p"]))}
    for k in range(1, N + 1):
        likelihoods[f"v{k}"] = Likelihood(lambda x, v, k=k: planar_fk(x[:, k], p["lengths"]), Precision(p["pi_v"][k - 1]))
    unit = Unit(
        "u",
        (N + 1, J),
        orders=2,
        dynamics=Intentions(p["W"], p["b"]),
        dynamics_precision=Precision(p["pi_x"]),
        likelihoods=likelihoods,
        prior_x=Prior(Precision(p["pi_eta_x"])),
        prior_v=Prior(Precision(p["pi_eta_v"])),
        cause_shape=(M,),
        batch_size=B,
    )
    agent = Agent([unit], dt=dt)
    unit.mu_x, unit.mu_v = p["mu_x"].clone(), p["mu_v"].clone()
    inputs = {"u": {"p": p["obs_p"].unsqueeze(1), "eta_x": p["eta_x"], "eta_v": p["eta_v"]}}
    for k in range(1, N + 1):
        inputs["u"][f"v{k}"] = p["obs_v"][k - 1].unsqueeze(1)
    return unit, agent, inputs, p


def factorised_errors(p):
    """Prediction errors (eq:pred_error, eq:eps_x) and the intention terms of eq:intention_dyn."""
    x, x1, v = p["mu_x"][:, 0], p["mu_x"][:, 1], p["mu_v"][:, 0]
    B, n = x.shape[0], x[0].numel()
    xf = x.reshape(B, n)
    e = torch.einsum("mij,bj->bmi", p["W"], xf) + p["b"] - xf[:, None]  # e_m = W_m x + b_m − x
    eta_prime = torch.einsum("bm,bmi->bi", v, e)  # η'_x = f(x, v)
    eps = {
        "p": p["obs_p"] - x[:, 0],
        "v": [p["obs_v"][k] - planar_fk(x[:, k + 1], p["lengths"]) for k in range(p["N"])],
        "eta_x": x - p["eta_x"],
        "eta_v": v - p["eta_v"],
        "x": x1 - eta_prime.reshape(x.shape),  # eq:eps_x
    }
    return eps, e


def test_factorised_entities_update():
    unit, agent, inputs, p = factorised_problem(seed=303)
    new_beliefs, _, _, _ = agent.update(inputs)
    eps, e = factorised_errors(p)
    x, x1, v = p["mu_x"][:, 0], p["mu_x"][:, 1], p["mu_v"][:, 0]
    B, n, dt = x.shape[0], x[0].numel(), p["dt"]

    # ∂_x f = Σ_m v_m (W_m − I), ∂_v f = [e_1, …, e_M]
    jac_x = torch.einsum("bm,mij->bij", v, p["W"] - torch.eye(n, dtype=F64))
    jac_v = e.transpose(1, 2)  # (B, n, M)
    w_x = (p["pi_x"] * eps["x"]).reshape(B, n)

    lik = torch.zeros_like(x)
    lik[:, 0] = p["pi_p"] * eps["p"]  # ∂g_p = selection of x_0
    for k in range(p["N"]):
        lik[:, k + 1] = planar_fk_vjp(x[:, k + 1], p["lengths"], p["pi_v"][k] * eps["v"][k])
    dyn_x = torch.einsum("bij,bi->bj", jac_x, w_x).reshape(x.shape)
    dx = x1 - p["pi_eta_x"] * eps["eta_x"] + lik + dyn_x
    dx1 = -p["pi_x"] * eps["x"]
    dv = -p["pi_eta_v"] * eps["eta_v"] + torch.einsum("bim,bi->bm", jac_v, w_x)

    new_x, new_v = new_beliefs["u"]
    assert_close(new_x[:, 0], x + dt * dx, EXACT, "0th-order update with factorised entities")
    assert_close(new_x[:, 1], x1 + dt * dx1, EXACT, "1st-order update -Π_x ε_x")
    assert_close(new_v, (v + dt * dv).unsqueeze(1), EXACT, "cause update with ∂_v f = [W_m x + b_m − x]_m")


# ----------------------------------------------------------------------------- eq:motor
@pytest.mark.parametrize("jacobian_kind", ["matrix", "scalar"])
@pytest.mark.parametrize("dt_action", [None, 0.03])
def test_motor_update(jacobian_kind, dt_action):
    gen = torch.Generator().manual_seed(404)
    B, n, o, dt = 4, 3, 3, 0.1
    A = randn(gen, n, o)
    mu_x, obs, a0 = randn(gen, B, 2, n), randn(gen, B, o), randn(gen, B, o if jacobian_kind == "scalar" else 2)
    pi_o = positive(gen, o)
    jac = randn(gen, o, 2) if jacobian_kind == "matrix" else torch.tensor(0.7, dtype=F64)  # ∂o/∂a

    unit = Unit("u", (n,), orders=2, likelihoods={"p": Likelihood(lambda x, v: torch.tanh(x @ A), Precision(pi_o))}, batch_size=B)
    action_map = LinearActionMap("u", "p", a0.shape[1], jacobian=[jac])
    agent = Agent([unit], dt=dt, action_map=action_map, dt_action=dt_action)
    unit.mu_x = mu_x.clone()
    agent.action = a0.clone()
    _, new_action, _, _ = agent.update({"u": {"p": obs.unsqueeze(1)}})

    w = pi_o * (obs - torch.tanh(mu_x[:, 0] @ A))  # Π_o ε_o
    grad_a = w @ jac if jacobian_kind == "matrix" else jac * w  # (∂o/∂a)ᵀ Π_o ε_o
    dt_a = dt if dt_action is None else dt_action
    assert_close(new_action, a0 - dt_a * grad_a, EXACT, "eq:motor")


# ----------------------------------------------------------------------------- generalised coordinates
def test_generalised_coordinates_three_orders():
    gen = torch.Generator().manual_seed(505)
    B, n, o, dt = 4, 3, 2, 0.1
    A_f, A_g = randn(gen, n, n), randn(gen, n, o)
    mu, obs = randn(gen, B, 3, n), randn(gen, B, o)
    pi_x = positive(gen, 2, n)  # one precision per dynamics order k = 0, 1
    pi_o = positive(gen, o)

    unit = Unit(
        "u",
        (n,),
        orders=3,
        dynamics=lambda x, v: x @ A_f.T,  # f(x) = A x
        dynamics_precision=Precision(pi_x),
        likelihoods={"p": Likelihood(lambda x, v: torch.tanh(x @ A_g), Precision(pi_o))},
        batch_size=B,
    )
    agent = Agent([unit], dt=dt)
    unit.mu_x = mu.clone()
    new_x, _ = agent.update({"u": {"p": obs.unsqueeze(1)}})[0]["u"]

    # F = ½ Σ_k εₖᵀ Πₖ εₖ + ½ ε_oᵀ Π_o ε_o,  εₖ = μ⁽ᵏ⁺¹⁾ − A μ⁽ᵏ⁾
    x0, x1, x2 = mu[:, 0], mu[:, 1], mu[:, 2]
    w0 = pi_x[0] * (x1 - x0 @ A_f.T)
    w1 = pi_x[1] * (x2 - x1 @ A_f.T)
    w_o = pi_o * (obs - torch.tanh(x0 @ A_g))
    dF0 = -w0 @ A_f - tanh_vjp(x0, A_g, w_o)  # ∂F/∂μ  (w @ A is Aᵀw per sample)
    dF1 = w0 - w1 @ A_f  # ∂F/∂μ'
    dF2 = w1  # ∂F/∂μ''
    expected = torch.stack([x0 + dt * (x1 - dF0), x1 + dt * (x2 - dF1), x2 + dt * (0 - dF2)], 1)
    assert_close(new_x, expected, EXACT, "D μ̃ − ∂F/∂μ̃ with three orders")


# ----------------------------------------------------------------------------- energies
@pytest.mark.parametrize("kind", ["scalar", "diagonal", "broadcast"])
def test_gaussian_energy_by_hand(kind):
    gen = torch.Generator().manual_seed(606)
    eps = randn(gen, 4, 2, 3)
    pi = {"scalar": positive(gen), "diagonal": positive(gen, 2, 3), "broadcast": positive(gen, 3)}[kind]
    # ½ εᵀΠε − ½ log|Π|, with |Π| the determinant of the full diagonal (2·3 entries)
    big_pi = torch.diag((pi * torch.ones(2, 3, dtype=F64)).flatten())
    quad = torch.stack([0.5 * e.flatten() @ big_pi @ e.flatten() for e in eps])
    expected = quad - 0.5 * torch.logdet(big_pi)
    assert_close(gaussian_energy(eps, pi), expected, EXACT, "gaussian_energy")
    assert_close(Precision(pi).energy(eps), expected, EXACT, "Precision.energy")


def test_free_energy_terms_by_hand():
    _, agent, inputs, p = factorised_problem(seed=707)
    F, terms = agent.free_energy(inputs)
    eps, _ = factorised_errors(p)
    expected = {
        "u/prior_x": energy_by_hand(eps["eta_x"], p["pi_eta_x"]),
        "u/prior_v": energy_by_hand(eps["eta_v"], p["pi_eta_v"]),
        "u/lik_p": energy_by_hand(eps["p"].unsqueeze(1), p["pi_p"]),
        "u/dynamics": energy_by_hand(eps["x"].unsqueeze(1), p["pi_x"]),
    }
    for k in range(p["N"]):
        expected[f"u/lik_v{k + 1}"] = energy_by_hand(eps["v"][k].unsqueeze(1), p["pi_v"][k])
    assert sorted(terms) == sorted(expected)
    for key, value in expected.items():
        assert_close(terms[key], value, EXACT, key)
    assert_close(F, sum(expected.values()), EXACT, "F = sum of the terms")


def test_free_energy_gradcheck():
    _, agent, inputs, p = factorised_problem(seed=808)
    mu_x = p["mu_x"].clone().requires_grad_()
    mu_v = p["mu_v"].clone().requires_grad_()

    def free_energy(mu_x, mu_v):
        return agent.free_energy(inputs, {"u": (mu_x, mu_v)})[0]

    assert torch.autograd.gradcheck(
        free_energy, (mu_x, mu_v), eps=GRADCHECK["eps"], atol=GRADCHECK["atol"], rtol=GRADCHECK["rtol"]
    )


# ----------------------------------------------------------------------------- learnable precision
@pytest.mark.parametrize("shape", [(), (3,), (2, 3)])
def test_learnable_precision_gradient(shape):
    gen = torch.Generator().manual_seed(909)
    value, eps = positive(gen, *shape), randn(gen, 5, 2, 3)
    precision = Precision(value, learnable=True)
    params = list(precision.parameters())
    assert len(params) == 1 and params[0] is precision.log_value
    assert_close(params[0].detach(), value.log(), EXACT, "the parameter is log Π")

    (grad,) = torch.autograd.grad(precision.energy(eps).sum(), params[0])
    # E = Σ_b Σ_entries (½ e^λ ε² − ½ λ): ∂E/∂λ = Σ over the entries that share λ of (½ π ε² − ½)
    per_entry = 0.5 * value * eps**2 - 0.5  # (B, 2, 3)
    expected = per_entry.sum(0).sum_to_size(shape) if shape else per_entry.sum()
    assert_close(grad, expected, EXACT, "∂E/∂log π")


def test_learnable_likelihood_precision_in_agent():
    gen = torch.Generator().manual_seed(910)
    B, n, o = 4, 3, 2
    A = randn(gen, n, o)
    mu_x, obs, value = randn(gen, B, 2, n), randn(gen, B, o), positive(gen, o)
    precision = Precision(value, learnable=True)
    unit = Unit("u", (n,), orders=2, likelihoods={"p": Likelihood(lambda x, v: torch.tanh(x @ A), precision)}, batch_size=B)
    agent = Agent([unit], dt=0.1)
    unit.mu_x = mu_x.clone()
    assert [name for name, _ in agent.named_parameters()] == ["units.u.likelihoods.p.precision.log_value"]

    F, _ = agent.free_energy({"u": {"p": obs.unsqueeze(1)}})
    (grad,) = torch.autograd.grad(F.sum(), precision.log_value)
    eps = obs - torch.tanh(mu_x[:, 0] @ A)
    assert_close(grad, (0.5 * value * eps**2 - 0.5).sum(0), EXACT, "∂F/∂log π_o")
