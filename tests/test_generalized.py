"""Generalized coordinates beyond the paper's two orders, against closed forms (float64).

* a cause path ``ṽ = [v, v']`` with the attractor ``f = k (v − x) + v'`` and a cause rate ``r``:
  ``μ̃ᵥ ← μ̃ᵥ + Δt (D μ̃ᵥ − r ∂F/∂μ̃ᵥ)`` with the gradient derived by hand;
* a likelihood declared ``linear`` predicts the same higher orders as the jvp path.
"""

from __future__ import annotations

import pytest
import torch

from pcaif import Agent, Attractor, Likelihood, Precision, Unit, generalized_prediction
from tests.common import EXACT, assert_close

D64 = torch.float64


pytestmark = pytest.mark.usefixtures("float64_default")


def test_cause_path_update_with_rate():
    g = torch.Generator().manual_seed(0)
    b, k, dt, rate = 3, 1.7, 0.1, 0.4
    pi_x, pi_o = torch.tensor(0.8), torch.tensor([[2.0], [0.6]])  # dynamics; target (two orders)
    unit = Unit(
        "u",
        (1,),
        orders=2,
        dynamics=Attractor(gain=k),
        dynamics_precision=Precision(pi_x),
        likelihoods={"t": Likelihood(lambda x, v: v[:, 0], Precision(pi_o), linear=True)},
        cause_shape=(1,),
        cause_orders=2,
        cause_rate=rate,
        batch_size=b,
    )
    agent = Agent([unit], dt=dt)
    unit.mu_x = torch.randn(b, 2, 1, generator=g)
    unit.mu_v = torch.randn(b, 2, 1, generator=g)
    obs = torch.randn(b, 2, 1, generator=g)
    new, _, _, _ = agent.update({"u": {"t": obs}})
    x, x1 = unit.mu_x[:, 0], unit.mu_x[:, 1]
    v, v1 = unit.mu_v[:, 0], unit.mu_v[:, 1]
    eps_x = x1 - (k * (v - x) + v1)  # dynamics error, order 0 only (K = 2)
    eps_o = obs - unit.mu_v  # both orders of the target observation
    dF_dv = -pi_x * k * eps_x - pi_o[0] * eps_o[:, 0]
    dF_dv1 = -pi_x * eps_x - pi_o[1] * eps_o[:, 1]
    expected_v = torch.stack([v + dt * (v1 - rate * dF_dv), v1 + dt * (0 - rate * dF_dv1)], dim=1)
    assert_close(new["u"][1], expected_v, EXACT)
    expected_x = torch.stack([x + dt * (x1 - pi_x * k * eps_x), x1 + dt * (-pi_x * eps_x)], dim=1)
    assert_close(new["u"][0], expected_x, EXACT)


def test_linear_likelihood_equals_the_jvp_path():
    g = torch.Generator().manual_seed(1)
    weights = torch.randn(3, 2, generator=g)

    def fn(x, v):
        return x @ weights + v[:, 0].sum(-1, keepdim=True)

    mu_x = torch.randn(4, 3, 3, generator=g)
    mu_v = torch.randn(4, 3, 2, generator=g)
    assert_close(generalized_prediction(fn, mu_x, mu_v, 3, linear=True), generalized_prediction(fn, mu_x, mu_v, 3), EXACT)


class _Pendulum(torch.nn.Module):
    """``x'' = −w² sin x − c x'``: a second-order equation (it reads the angle and the velocity)."""

    order = 2

    def __init__(self, w: float, c: float):
        super().__init__()
        self.w, self.c = w, c

    def forward(self, x, v):
        return -(self.w**2) * torch.sin(x[:, 0]) - self.c * x[:, 1]


def test_second_order_dynamics_update_in_closed_form():
    g = torch.Generator().manual_seed(3)
    b, w, c, dt = 4, 1.3, 0.7, 0.05
    pi = torch.tensor([[1.5], [0.4]])  # one precision per error order
    unit = Unit("u", (1,), orders=4, dynamics=_Pendulum(w, c), dynamics_precision=Precision(pi), batch_size=b)
    agent = Agent([unit], dt=dt)
    unit.mu_x = torch.randn(b, 4, 1, generator=g)
    x0, x1, x2, x3 = unit.mu_x.unbind(1)
    # the errors of the acceleration and the jerk; the angle and the velocity are the state, not predicted
    e0 = x2 + w**2 * torch.sin(x0) + c * x1
    e1 = x3 + w**2 * torch.cos(x0) * x1 + c * x2
    terms = agent.energy_terms({})
    assert_close(terms["u/dynamics"], 0.5 * (pi[0] * e0**2 + pi[1] * e1**2).sum(-1) - 0.5 * pi.log().sum(), EXACT)
    grads = [
        pi[0] * e0 * w**2 * torch.cos(x0) - pi[1] * e1 * w**2 * torch.sin(x0) * x1,
        pi[0] * e0 * c + pi[1] * e1 * w**2 * torch.cos(x0),
        pi[0] * e0 + pi[1] * e1 * c,
        pi[1] * e1,
    ]
    motion = [x1, x2, x3, torch.zeros_like(x3)]  # D μ̃
    expected = torch.stack([m + dt * (d - gr) for m, d, gr in zip(unit.mu_x.unbind(1), motion, grads, strict=True)], 1)
    new, _, _, _ = agent.update({})
    assert_close(new["u"][0], expected, EXACT)


def test_windowed_prediction_of_a_linear_equation_equals_the_jvp_path():
    g = torch.Generator().manual_seed(4)
    weights = torch.randn(2, 3, 3, generator=g)

    def fn(x, v):  # x (B, 2, 3): a linear second-order equation
        return torch.einsum("bks,kst->bt", x, weights)

    mu_x = torch.randn(5, 4, 3, generator=g)
    jvp_path = generalized_prediction(fn, mu_x, None, 3, window=2)
    assert_close(generalized_prediction(fn, mu_x, None, 3, linear=True, window=2), jvp_path, EXACT)
    assert_close(jvp_path[:, 1], fn(mu_x[:, 1:3], None), EXACT)  # order k reads orders k..k+1


@pytest.mark.parametrize(
    ("order", "orders", "message"),
    [(2, 2, "dynamics of order 2 need orders >= 3"), (0, 3, "dynamics.order must be an integer >= 1"), (1.5, 3, "integer")],
)
def test_dynamics_order_is_checked(order, orders, message):
    dynamics = _Pendulum(1.0, 0.0)
    dynamics.order = order
    with pytest.raises(ValueError, match=message):
        Unit("u", (1,), orders=orders, dynamics=dynamics, dynamics_precision=Precision(1.0))
