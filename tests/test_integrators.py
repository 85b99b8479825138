"""The integrators of the belief flow (``pcaif.core.integrators``), in float64.

Oracles, grouped:

* closed forms: on a linear-Gaussian unit (``F`` quadratic, ``H`` written out by hand) the implicit step
  is ``δ (I + δ H)⁻¹ (D μ̃ − ∂F/∂μ̃)`` and the exponential step the linear flow's exact solution
  ``μ̃₀ + J⁻¹ (e^{δJ} − I) f₀`` (``J = D − H``), which Euler substeps approach at first order; on a stiff
  quadratic prior ``½ λ (x − η)²`` the error is multiplied by ``1 − δλ`` a Euler step (diverging for
  ``δλ > 2``), by ``1 / (1 + δλ)`` an implicit one and by ``e^{−δλ}`` an exponential one.
* autograd: ``per_agent_hessian`` equals the blocks of ``torch.autograd.functional.hessian`` on a
  nonlinear IE pair; with causes and a ``cause_rate`` ``r`` the step is ``δ (I + δ R H)⁻¹ (D μ̃ − R ∂F/∂μ̃)``.
* the paper's update: where Euler converges, both reach the same energy minimum; batch equals loop.
* the IE arm (``Π_e`` 3, one substep, ``dt`` 0.3): Euler diverges, the implicit step reaches the ball.
* a Hessian entry autograd cannot give (a norm's second derivative at zero) counts as no curvature: that
  agent's step is Euler's, the others' are unchanged.
* error paths: unknown names, a bad ``hessian_every``, and the compiled path, which falls back to the eager implicit step.
* ``benchmarks/bench_stiffness.py``, smoke-run with tiny arguments.
"""

from __future__ import annotations

import importlib
import json
import math
import warnings
from pathlib import Path

import pytest
import torch

from pcaif import Agent, Attractor, Likelihood, Precision, Prior, Unit, rollout
from pcaif.bodies import IEArmSettings, IELinkSettings, build_ie_arm
from pcaif.core.errors import DivergenceError
from pcaif.core.generalized import shift
from pcaif.core.integrators import (
    INTEGRATORS,
    Euler,
    ExponentialEuler,
    LinearlyImplicitEuler,
    get_integrator,
    per_agent_hessian,
    shift_matrix,
)
from pcaif.core.settings import ConfigError, IntegratorSettings
from pcaif.core.unit import flatten_beliefs, unflatten_beliefs
from pcaif.core.update import UpdateFunction, leaves
from tests.agents import ie_pair
from tests.common import EXACT, assert_close

F64 = torch.float64
pytestmark = pytest.mark.usefixtures("float64_default")


def randn(gen: torch.Generator, *shape: int) -> torch.Tensor:
    return torch.randn(shape, generator=gen, dtype=F64)


def positive(gen: torch.Generator, *shape: int) -> torch.Tensor:
    """Random precisions in [0.5, 2)."""
    return 0.5 + 1.5 * torch.rand(shape, generator=gen, dtype=F64)


def linear_gaussian(gen: torch.Generator, batch: int, n: int = 3, o: int = 2, integrator="implicit", dt: float = 0.3):
    """A unit of two orders: ``½ π_η (x − η)² + ½ π_o (o − x A)² + ½ π_x (x' − (ρ − x))²``; and its inputs."""
    a, rho = randn(gen, n, o), randn(gen, n)
    pi_eta, pi_o, pi_x = positive(gen, n), positive(gen, o), positive(gen, n)
    unit = Unit(
        "u",
        (n,),
        orders=2,
        dynamics=Attractor(target=rho),
        dynamics_precision=Precision(pi_x),
        likelihoods={"p": Likelihood(lambda x, v: x @ a, Precision(pi_o), linear=True)},
        prior_x=Prior(Precision(pi_eta)),
        batch_size=batch,
    )
    agent = Agent([unit], dt=dt, integrator=integrator)
    unit.mu_x = randn(gen, batch, 2, n)
    inputs = {"u": {"p": randn(gen, batch, 1, o), "eta_x": randn(gen, batch, n)}}
    return agent, inputs, (a, rho, pi_eta, pi_o, pi_x)


def stiff_prior(lam: float, integrator: str, dt: float = 0.1, batch: int = 2):
    """``½ λ (x − η)²`` on one order: the flow ``ẋ = −λ (x − η)``."""
    unit = Unit("u", (2,), orders=1, prior_x=Prior(Precision(lam)), init_state=1.0, batch_size=batch)
    return Agent([unit], dt=dt, integrator=integrator), {"u": {"eta_x": torch.zeros(batch, 2, dtype=F64)}}


def flat_free_energy(agent: Agent, inputs, beliefs):
    """``(z (B, N), f)``: the beliefs as one row per agent, and ``f(z) = Σ_b F_b`` for autograd's Hessian."""
    tensors, structure = flatten_beliefs(beliefs)
    batch, sizes = tensors[0].shape[0], [t[0].numel() for t in tensors]
    z = torch.cat([t.reshape(batch, -1) for t in tensors], 1)

    def f(z):
        parts = [p.reshape(t.shape) for p, t in zip(z.split(sizes, 1), tensors, strict=True)]
        return agent.free_energy(inputs, unflatten_beliefs(iter(parts), structure))[0].sum()

    return z, f


def hessian_blocks(f, z: torch.Tensor) -> torch.Tensor:
    """The ``(B, N, N)`` diagonal blocks of autograd's full ``(B N, B N)`` Hessian."""
    full = torch.autograd.functional.hessian(f, z)  # (B, N, B, N)
    return torch.stack([full[b, :, b, :] for b in range(z.shape[0])])


# ----------------------------------------------------------------------------- closed forms
def test_implicit_step_is_the_closed_form_on_a_linear_gaussian_unit():
    gen = torch.Generator().manual_seed(7)
    batch, n, dt = 4, 3, 0.3
    agent, inputs, (a, rho, pi_eta, pi_o, pi_x) = linear_gaussian(gen, batch, n, dt=dt)
    mu = agent.units["u"].mu_x.clone()
    x, x1 = mu[:, 0], mu[:, 1]
    eps_o = inputs["u"]["p"][:, 0] - x @ a
    eps_x = x1 - (rho - x)
    grad = torch.cat([pi_eta * (x - inputs["u"]["eta_x"]) - (pi_o * eps_o) @ a.T + pi_x * eps_x, pi_x * eps_x], 1)
    h_xx = torch.diag(pi_eta) + a @ torch.diag(pi_o) @ a.T + torch.diag(pi_x)
    hessian = torch.cat([torch.cat([h_xx, torch.diag(pi_x)], 1), torch.cat([torch.diag(pi_x), torch.diag(pi_x)], 1)], 0)
    shift = torch.cat([x1, torch.zeros_like(x1)], 1)  # D μ̃ = [x', 0]
    step = dt * torch.linalg.solve(torch.eye(2 * n, dtype=F64) + dt * hessian, (shift - grad).T).T  # (B, 2n)

    new, _, _, _ = agent.update(inputs)
    assert_close(new["u"][0], mu + step.reshape(batch, 2, n), EXACT, "δ (I + δH)⁻¹ (Dμ̃ − ∂F/∂μ̃)")


def linear_flow_solution(agent: Agent, inputs, dt: float) -> torch.Tensor:
    """``μ̃(δ)`` of the linear flow ``dμ̃/dt = f₀ + J (μ̃ − μ̃₀)`` of a quadratic ``F`` (one unit, states only):
    ``μ̃₀ + J⁻¹ (e^{δJ} − I) f₀``, ``J = D − H`` with ``H`` from autograd and ``D`` the order shift."""
    mu = agent.units["u"].mu_x.clone()  # (B, K, n)
    z, f = flat_free_energy(agent, inputs, agent.beliefs())
    hessian, grad = hessian_blocks(f, z), torch.autograd.functional.jacobian(f, z)
    k, n = mu.shape[1:]
    d = torch.kron(torch.diag(torch.ones(k - 1, dtype=F64), 1), torch.eye(n, dtype=F64))  # (μ₁, …, μ_{K−1}, 0)
    jacobian = d - hessian  # (B, N, N)
    f0 = mu.flatten(1) @ d.T - grad
    grown = torch.linalg.matrix_exp(dt * jacobian) - torch.eye(k * n, dtype=F64)
    return mu + torch.linalg.solve(jacobian, (grown @ f0.unsqueeze(-1))).squeeze(-1).reshape(mu.shape)


def test_exponential_step_is_the_exact_linear_flow_and_the_limit_of_euler_substeps():
    """On the linear-Gaussian unit the flow is linear, so one exponential step is its exact solution over
    ``δ`` (which ``linear_flow_solution`` writes with ``J⁻¹``, not the step's block exponential); Euler in
    ``K`` substeps approaches it at first order: its error halves when ``K`` doubles."""
    gen = torch.Generator().manual_seed(7)
    dt = 0.6
    agent, inputs, _ = linear_gaussian(gen, 3, dt=dt, integrator="exponential")
    exact = linear_flow_solution(agent, inputs, dt)
    assert_close(agent.update(inputs).beliefs["u"][0], exact, EXACT, "δ φ₁(δJ) f₀")
    errors = []
    for substeps in (256, 512):
        agent.integrator, agent.substeps = Euler(), substeps
        errors.append((agent.update(inputs).beliefs["u"][0] - exact).abs().max().item())
    assert errors[1] < 1e-3 and 1.9 < errors[0] / errors[1] < 2.1, errors


def states_and_causes(integrator: str, batch: int = 3, n: int = 2, c: int = 2, o: int = 3, rate: float = 0.4, dt: float = 0.5):
    """A linear-Gaussian unit of ``n`` states (one order) and ``c`` causes of two orders at ``cause_rate`` ``rate``,
    its inputs, and ``(z, F, ∂F/∂z (B, N), H (B, N, N), R (N,))`` at its beliefs, ``z = [x, v, v']``."""
    gen = torch.Generator().manual_seed(11)
    a, w = randn(gen, n, o), randn(gen, c, o)
    unit = Unit(
        "u",
        (n,),
        orders=1,
        likelihoods={"p": Likelihood(lambda x, v: x @ a + v[:, 0] @ w, Precision(positive(gen, o)), linear=True)},
        prior_x=Prior(Precision(positive(gen, n))),
        prior_v=Prior(Precision(positive(gen, 2, c))),
        cause_shape=(c,),
        cause_orders=2,
        cause_rate=rate,
        batch_size=batch,
    )
    agent = Agent([unit], dt=dt, integrator=integrator)
    unit.mu_x, unit.mu_v = randn(gen, batch, 1, n), randn(gen, batch, 2, c)
    inputs = {"u": {"p": randn(gen, batch, 1, o), "eta_x": randn(gen, batch, n), "eta_v": randn(gen, batch, 2, c)}}
    z, f = flat_free_energy(agent, inputs, agent.beliefs())
    rates = torch.tensor([1.0] * n + [rate] * 2 * c, dtype=F64)
    return agent, inputs, (z, torch.autograd.functional.jacobian(f, z), hessian_blocks(f, z), rates)


def flat_update(agent: Agent, inputs) -> torch.Tensor:
    """The updated ``[x, v, v']`` of :func:`states_and_causes`'s unit, one row per agent."""
    new = agent.update(inputs).beliefs["u"]
    return torch.cat([new[0].flatten(1), new[1].flatten(1)], 1)


def test_exponential_step_scales_the_causes_flow_by_their_rate():
    """States and causes of two orders with ``cause_rate`` 0.4: the flow ``dμ̃/dt = D μ̃ − R ∂F/∂μ̃`` is linear, and
    one exponential step is its exact solution ``μ̃₀ + J⁻¹ (e^{δJ} − I) f₀`` with ``J = D − R H`` written out here
    (``R`` 1 on the states, 0.4 on the causes; ``H`` from autograd), not with the step's ``R^½`` symmetrisation."""
    n, c, dt = 2, 2, 0.5
    agent, inputs, (z, grad, hessian, rates) = states_and_causes("exponential", n=n, c=c, dt=dt)
    size = z.shape[1]
    d = torch.zeros(size, size, dtype=F64)
    d[n : n + c, n + c :] = torch.eye(c, dtype=F64)  # v ← v'
    jacobian = d - rates[:, None] * hessian
    f0 = z @ d.T - rates * grad
    grown = torch.linalg.matrix_exp(dt * jacobian) - torch.eye(size, dtype=F64)
    exact = z + torch.linalg.solve(jacobian, (grown @ f0.unsqueeze(-1))).squeeze(-1)
    assert_close(flat_update(agent, inputs), exact, EXACT, "J = D − R H")


def test_shift_matrix_is_the_order_shift():
    gen = torch.Generator().manual_seed(12)
    beliefs = [randn(gen, 2, 3, 4), randn(gen, 2, 1, 2), randn(gen, 2, 2, 1, 3)]
    flat = torch.cat([b.flatten(1) for b in beliefs], 1)
    shifted = torch.cat([shift(b).flatten(1) for b in beliefs], 1)
    assert_close(flat @ shift_matrix(beliefs).T, shifted, EXACT)


@pytest.mark.parametrize(
    "integrator, factor",
    [("euler", 1 - 3.0), ("implicit", 1 / (1 + 3.0)), ("exponential", float(torch.exp(torch.tensor(-3.0, dtype=F64))))],
)
def test_stiff_quadratic_euler_diverges_implicit_contracts(integrator, factor):
    agent, inputs = stiff_prior(30.0, integrator)  # δλ = 3 > 2
    errors = [agent.units["u"].mu_x[:, 0].clone()]
    for _ in range(12):
        agent.step(inputs=inputs)
        errors.append(agent.units["u"].mu_x[:, 0].clone())
    for before, after in zip(errors, errors[1:], strict=False):
        assert_close(after, factor * before, EXACT, f"{integrator}: the error is multiplied by {factor}")
    growth = (errors[-1].abs() / errors[0].abs()).max().item()
    assert (growth > 1e3) if integrator == "euler" else (growth < 1e-6)


def test_implicit_step_takes_no_curvature_where_autograd_gives_none():
    """``F_b = ½ λ |μ_b|² + k |μ_b − c|`` with agent 0 exactly at ``c``: the norm's second derivative there is
    not finite (autograd gives NaN), so agent 0's step is the Euler step ``−δ ∂F/∂μ`` (the norm's gradient
    at 0 is 0: ``−δ λ μ``); agent 1, away from ``c``, gets the implicit step of its own Hessian
    ``λ I + k (I − u uᵀ) / |μ − c|`` (``u`` the unit vector of ``μ − c``)."""
    lam, k, dt = 3.0, 0.5, 0.4
    mu = torch.tensor([[[0.3, -0.2]], [[1.0, 0.5]]], dtype=F64).requires_grad_(True)  # (B, K = 1, 2)
    centre = torch.tensor([0.3, -0.2], dtype=F64)
    free_energy = 0.5 * lam * mu.square().sum((1, 2)) + k * (mu[:, 0] - centre).norm(dim=-1)
    (new,), _ = LinearlyImplicitEuler().step(free_energy, [mu], [1.0], [], dt)
    assert bool(torch.isfinite(new).all())
    assert_close(new[0, 0], mu[0, 0].detach() * (1 - dt * lam), EXACT)
    x = mu[1, 0].detach()
    r = x - centre
    u = r / r.norm()
    hessian = lam * torch.eye(2, dtype=F64) + k * (torch.eye(2, dtype=F64) - torch.outer(u, u)) / r.norm()
    force = -(lam * x + k * u)
    assert_close(new[1, 0], x + dt * torch.linalg.solve(torch.eye(2, dtype=F64) + dt * hessian, force), EXACT)


@pytest.mark.parametrize("cls", [LinearlyImplicitEuler, ExponentialEuler])
def test_hessian_every_reuses_a_constant_hessian(cls):
    """On a quadratic ``F`` the Hessian is constant, so reusing it changes nothing."""
    runs = []
    for every in (1, 3):
        agent, inputs, _ = linear_gaussian(torch.Generator().manual_seed(3), 2, integrator=cls(every))
        for _ in range(7):
            agent.step(inputs=inputs)
        runs.append(agent.units["u"].mu_x.clone())
    assert_close(runs[1], runs[0], EXACT)


def test_hessian_every_drops_the_kept_hessian_when_the_batch_changes():
    integrator = LinearlyImplicitEuler(hessian_every=5)
    for batch in (2, 3):
        agent, inputs, _ = linear_gaussian(torch.Generator().manual_seed(4), batch, integrator=integrator)
        fresh, _, _ = linear_gaussian(torch.Generator().manual_seed(4), batch)
        assert_close(agent.update(inputs).beliefs["u"][0], fresh.update(inputs).beliefs["u"][0], EXACT)


# ----------------------------------------------------------------------------- autograd
def test_per_agent_hessian_equals_autograd_on_an_ie_pair():
    agent, plant = ie_pair(3)
    inputs, _ = agent.sensors.read(plant.reset(0))
    gen = torch.Generator().manual_seed(5)
    beliefs = {
        n: (x + 0.1 * randn(gen, *x.shape), v if v is None else v + 0.1 * randn(gen, *v.shape))
        for n, (x, v) in agent.beliefs().items()
    }
    wrt = leaves(beliefs)
    tensors = flatten_beliefs(wrt)[0]
    with torch.enable_grad():
        grads = torch.autograd.grad(agent.free_energy(inputs, wrt)[0].sum(), tensors, create_graph=True)
        hessian = per_agent_hessian(grads, tensors)
    z, f = flat_free_energy(agent, inputs, beliefs)
    assert hessian.shape == (3, 34, 34)
    assert_close(hessian, hessian_blocks(f, z), EXACT)


def test_implicit_step_with_causes_scales_by_the_cause_rate():
    """``δ (I + δ R H)⁻¹ (D μ̃ − R ∂F/∂μ̃)`` with ``R`` = 1 on the states and ``r`` on the causes' path."""
    batch, n, c, dt = 3, 2, 2, 0.5
    agent, inputs, (z, grad, hessian, rates) = states_and_causes("implicit", batch=batch, n=n, c=c, dt=dt)
    mu_v = agent.units["u"].mu_v
    shift = torch.cat([torch.zeros(batch, n, dtype=F64), mu_v[:, 1], torch.zeros(batch, c, dtype=F64)], 1)
    matrix = torch.eye(n + 2 * c, dtype=F64) + dt * rates[:, None] * hessian
    step = dt * torch.linalg.solve(matrix, (shift - rates * grad).unsqueeze(-1)).squeeze(-1)
    assert_close(flat_update(agent, inputs), z + step, EXACT)


# ----------------------------------------------------------------------------- against the paper's update
def tanh_unit(gen: torch.Generator, batch: int) -> Unit:
    """One order: ``½ π_o (o − tanh(x A))² + ½ π_η (x − η)²``, nonlinear and not stiff."""
    a = randn(gen, 3, 2)
    likelihood = Likelihood(lambda x, v: torch.tanh(x @ a), Precision(positive(gen, 2)))
    return Unit("u", (3,), orders=1, likelihoods={"p": likelihood}, prior_x=Prior(Precision(positive(gen, 3))), batch_size=batch)


def test_implicit_and_euler_reach_the_same_energy_minimum():
    finals = {}
    for integrator in INTEGRATORS:
        gen = torch.Generator().manual_seed(2)
        agent = Agent([tanh_unit(gen, 2)], dt=0.2, integrator=integrator)
        inputs = {"u": {"p": randn(gen, 2, 1, 2), "eta_x": randn(gen, 2, 3)}}
        for _ in range(400):
            agent.step(inputs=inputs)
        finals[integrator] = agent.units["u"].mu_x.clone()
        z, f = flat_free_energy(agent, inputs, agent.beliefs())
        assert torch.autograd.functional.jacobian(f, z).abs().max() < 1e-12, f"{integrator}: ∂F/∂μ = 0 at the end"
    assert_close(finals["implicit"], finals["euler"], EXACT)
    assert_close(finals["exponential"], finals["euler"], EXACT)


@pytest.mark.parametrize("method", ["implicit", "exponential"])
def test_implicit_batch_equals_loop(method):
    batch = 3
    agent, plant = ie_pair(batch, targets={"ball": (-1, [[1.2, 1.5], [0.3, 2.0], [-1.0, 1.4]])})
    agent.integrator = get_integrator(method)
    inputs, _ = agent.sensors.read(plant.reset(0))
    gen = torch.Generator().manual_seed(9)
    beliefs = {
        n: (x + 0.2 * randn(gen, *x.shape), v if v is None else v + 0.2 * randn(gen, *v.shape))
        for n, (x, v) in agent.beliefs().items()
    }
    action = 0.1 * randn(gen, *agent.action.shape)
    together = agent.update(inputs, beliefs, action)
    single, _ = ie_pair(1)
    single.integrator = get_integrator(method)
    for b in range(batch):
        one = single.update(
            {u: {k: t[b : b + 1] for k, t in d.items()} for u, d in inputs.items()},
            {n: (x[b : b + 1], None if v is None else v[b : b + 1]) for n, (x, v) in beliefs.items()},
            action[b : b + 1],
        )
        for name, (x, v) in one.beliefs.items():
            assert_close(x, together.beliefs[name][0][b : b + 1], EXACT, f"agent {b}, unit {name}")
            assert_close(v, None if v is None else together.beliefs[name][1][b : b + 1], EXACT)
        assert_close(one.action, together.action[b : b + 1], EXACT, f"agent {b}: action")


def test_euler_is_the_default():
    agent, inputs, _ = linear_gaussian(torch.Generator().manual_seed(1), 2, integrator="euler")
    assert isinstance(Agent(list(agent.units.values()), dt=0.3).integrator, Euler)
    assert isinstance(UpdateFunction(agent.free_energy, {}).integrator, Euler)
    assert isinstance(IntegratorSettings().make_integrator(), Euler)


# ----------------------------------------------------------------------------- the IE arm
def stiff_arm(method: str):
    arm = IEArmSettings(targets=[{"name": "ball", "start": [200.0, 150.0]}], ie=IELinkSettings(pi_extrinsic=3.0))
    agent, plant, _ = build_ie_arm(arm, IntegratorSettings(dt=0.3, substeps=1))
    agent.integrator = IntegratorSettings(method=method).make_integrator()
    return agent, plant, arm.reach_tolerance


def test_stiff_ie_arm_one_substep_euler_diverges():
    agent, plant, _ = stiff_arm("euler")
    with pytest.raises(DivergenceError, match="unstable"):
        rollout(agent, plant, 30, seed=0, progress=False)


@pytest.mark.parametrize("method", ["implicit", "exponential"])
def test_stiff_ie_arm_reaches_the_ball_in_one_implicit_or_exponential_step(method):
    agent, plant, tolerance = stiff_arm(method)
    obs, closest = plant.reset(0), float("inf")
    for _ in range(60):  # first within the tolerance at step 53 (Euler in 4 substeps: 77)
        obs, _ = plant.step(agent.step(obs).action)
        closest = min(closest, (obs["hand"] - obs["ball"]).norm(dim=-1).item())
    assert closest < tolerance


# ----------------------------------------------------------------------------- error paths
def test_unknown_integrator_names_the_valid_ones():
    unit = Unit("u", (1,), orders=1)
    with pytest.raises(ValueError, match=r"\['euler', 'exponential', 'implicit'\].*'rk4'"):
        Agent([unit], dt=0.1, integrator="rk4")
    with pytest.raises(ValueError, match="one of"):
        get_integrator(3)
    with pytest.raises(ConfigError, match=r"method must be one of \['euler', 'exponential', 'implicit'\]"):
        IntegratorSettings(method="rk4").validate()
    with pytest.raises(ConfigError, match="hessian_every applies to methods 'exponential' and 'implicit' only"):
        IntegratorSettings(hessian_every=2).validate()
    with pytest.raises(ValueError, match="hessian_every must be an integer >= 1"):
        LinearlyImplicitEuler(0)


@pytest.mark.parametrize("method, factor", [("implicit", 1 / (1 + 3.0)), ("exponential", math.exp(-3.0))])
def test_compiled_update_falls_back_to_eager_for_the_implicit_integrator(method, factor):
    """The implicit and exponential steps cannot be traced: ``compile_update`` warns once, naming why, and the
    agent takes the eager steps, each multiplying the error by ``1 / (1 + δλ)`` or ``e^{−δλ}``."""
    agent, inputs = stiff_prior(30.0, method)
    agent.compile_update(inductor=False)
    start = agent.units["u"].mu_x[:, 0].clone()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(3):
            agent.step(inputs=inputs)
    (message,) = [str(w.message) for w in caught]
    assert f"integrator '{method}' cannot be traced or compiled" in message and "runs eagerly" in message
    assert_close(agent.units["u"].mu_x[:, 0], start * factor**3, EXACT, "three eager steps")


# ----------------------------------------------------------------------------- the benchmark, smoke-run
def test_bench_stiffness_quick_run(monkeypatch, tmp_path):
    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parent.parent / "benchmarks"))
    monkeypatch.setattr(importlib.import_module("_results"), "RESULTS", tmp_path)
    importlib.import_module("bench_stiffness").main(["--quick", "--steps", "12", "--timing-steps", "1", "--every", "2"])
    rows = json.loads((tmp_path / "bench_stiffness.json").read_text())["rows"]
    stability = [r for r in rows if r["table"] == "stability"]
    euler_1, euler_k, *_ = [r for r in stability if r["method"] == "euler"]  # 1, the fewest stable and 16 (δλ_max 8)
    implicit, implicit_every = [r for r in stability if r["method"] == "implicit"]
    assert euler_1["status"] == "diverged" and euler_k["status"] == "ok" and euler_k["substeps"] > 1
    assert implicit["status"] == implicit_every["status"] == "ok" and implicit_every["hessian_every"] == 2
    assert {r["batch"] for r in rows if r["table"] == "cost"} == {1, 64}


def test_the_runner_gives_a_task_the_configured_integrator():
    from pcaif.runner import build_job, resolve_config
    from pcaif.tasks import get_task

    for task in ("reach", "random_reach"):
        cfg = resolve_config(task, {"integrator": {"method": "implicit", "hessian_every": 2}})
        agent, _ = build_job(get_task(task)(cfg))
        assert agent.integrator.name == "implicit" and agent.integrator.hessian_every == 2, task
