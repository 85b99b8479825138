"""The hybrid agent in the control loop: evidence accumulation, comparison at window ends, hooks, errors.

Oracles (float64, EXACT): a 1-D unit with point intentions ``iₘ(x) = ρₘ`` (``fₘ = ρₘ − x``) and a
stay intention, whose posterior precision of ``x'`` is known in closed form (``P = Πₓ + Π_o'``: the
dynamics error and the observed velocity are the only terms in ``μ'``). For Gaussians, BMR equals
the conjugate evidence of the pseudo-observation ``o = (P μ' − Π η')/Π_o'`` that the posterior implies:
``Lₘ = ln N(o; fₘ, Π⁻¹ + Π_o'⁻¹) − ln N(o; η', Π⁻¹ + Π_o'⁻¹)``; ``l = Σ_t Δt Lₘ``; ``v = softmax(ln H + l)``.
"""

from __future__ import annotations

import copy
import io

import pytest
import torch
from torch.distributions import Normal

from pcaif import Attractor, Intentions, Likelihood, Precision, Prior, Unit
from pcaif.core.errors import DivergenceError
from pcaif.hybrid import CategoricalCause, HybridAgent, HybridUnit, stay_intention, with_stay
from tests.common import EXACT, assert_close

RHO = (1.0, -0.5)  #: the intentions' target states; the third intention is "stay"
PI_X, PI_O, PI_VEL, DT = 1.5, 2.0, 0.8, 0.1


pytestmark = pytest.mark.usefixtures("float64_default")


def make_unit(name: str = "arm", batch: int = 1, **kw) -> Unit:
    intentions = with_stay(Intentions(torch.zeros(2, 1, 1), torch.tensor(RHO).view(2, 1)))
    options = dict(
        orders=2,
        init_state=0.2,
        dynamics=intentions,
        dynamics_precision=Precision(PI_X),
        likelihoods={"p": Likelihood(lambda x, v: x, Precision(torch.tensor([[PI_O], [PI_VEL]])), linear=True)},
        cause_shape=(3,),
        batch_size=batch,
    )
    options.update(kw)
    return Unit(name, (1,), **options)


def make_agent(batch: int = 1, window: int = 4, units=("arm",), prior=None, listeners=()) -> HybridAgent:
    built = [make_unit(n, batch) for n in units]
    hybrids = [HybridUnit(u, "goal", posterior_precision=PI_X + PI_VEL) for u in built]
    cause = CategoricalCause("goal", 3, window=window, prior=prior, batch_size=batch)
    return HybridAgent(built, hybrids=hybrids, causes=[cause], listeners=listeners, dt=DT)


def observations(steps: int, batch: int, seed: int, units=("arm",)) -> list[dict]:
    """Seeded inputs: an angle moving toward ρ₀ and its velocity, with noise."""
    g = torch.Generator().manual_seed(seed)
    out = []
    for t in range(steps):
        angle = 0.2 + 0.8 * (1 - 0.9**t) + 0.05 * torch.randn(batch, 1, 1, generator=g)
        velocity = 0.3 * 0.9**t + 0.05 * torch.randn(batch, 1, 1, generator=g)
        out.append({u: {"p": torch.cat([angle, velocity], dim=1)} for u in units})
    return out


def oracle_log_evidence(unit: Unit, probs: torch.Tensor) -> torch.Tensor:
    """``Lₘ`` ``(B, 3)`` by the conjugate pseudo-observation, from the unit's current beliefs."""
    x, mu = unit.mu_x[:, 0, 0], unit.mu_x[:, 1, 0]  # (B,)
    f = torch.stack([RHO[0] - x, RHO[1] - x, torch.zeros_like(x)], dim=-1)  # (B, 3); stay: 0
    eta = (probs * f).sum(-1)
    o = ((PI_X + PI_VEL) * mu - PI_X * eta) / PI_VEL
    scale = torch.tensor(1 / PI_X + 1 / PI_VEL).sqrt()
    return Normal(f, scale).log_prob(o.unsqueeze(-1)) - Normal(eta, scale).log_prob(o).unsqueeze(-1)


def test_window_accumulates_the_evidence_and_compares_with_the_prior():
    prior = torch.tensor([0.2, 0.3, 0.5])
    agent = make_agent(window=4, prior=prior)
    unit, cause = agent.units["arm"], agent.causes["goal"]
    v, log_prior = prior.clone(), prior.log()
    for window in range(3):
        l_sum = torch.zeros(1, 3)
        for t, obs in enumerate(observations(4, 1, seed=window)):
            agent.step(inputs=obs)
            l_sum = l_sum + DT * oracle_log_evidence(unit, v.view(1, 3))
            if t < 3:  # v is held through the window, whatever the gradient on μ_v says
                assert_close(unit.mu_v[:, 0], v.view(1, 3), EXACT)
                assert_close(agent.hybrids["arm"].accumulated, l_sum, EXACT)
        v = torch.softmax(log_prior + l_sum[0], -1)  # eq:disc_v
        assert_close(cause.probs[0], v, EXACT, msg=f"window {window}")
        assert_close(unit.mu_v[0, 0], v, EXACT)
        assert_close(cause.last_evidence, l_sum, EXACT)
        assert_close(agent.hybrids["arm"].accumulated, torch.zeros(1, 3), EXACT)  # the accumulation starts over


def test_the_dynamics_use_the_categorical_full_prior():
    """eq:traj_prior: the unit's dynamics energy is ½ Π (μ' − Σₘ vₘ fₘ)² − ½ ln Π with v the cause's probabilities."""
    prior = torch.tensor([0.6, 0.1, 0.3])
    agent = make_agent(prior=prior)
    unit = agent.units["arm"]
    x, mu = unit.mu_x[0, 0, 0].clone(), unit.mu_x[0, 1, 0].clone()
    out = agent.step(inputs=observations(1, 1, seed=0)[0])
    eta = prior[0] * (RHO[0] - x) + prior[1] * (RHO[1] - x)
    want = 0.5 * PI_X * (mu - eta) ** 2 - 0.5 * torch.log(torch.tensor(PI_X))
    assert_close(out.terms["arm/dynamics"][0], want, EXACT)


def test_evidence_of_units_sharing_a_cause_adds_up():
    seen = []
    agent = make_agent(window=3, units=("a", "b"), listeners=[lambda cause, evidence: seen.append(evidence.clone())])
    a, b = agent.units["a"], agent.units["b"]
    inputs_a, inputs_b = observations(3, 1, seed=1, units=("a",)), observations(3, 1, seed=2, units=("b",))
    total = torch.zeros(1, 3)
    v = torch.full((1, 3), 1 / 3)
    for obs_a, obs_b in zip(inputs_a, inputs_b, strict=True):
        agent.step(inputs={**obs_a, **obs_b})
        total = total + DT * (oracle_log_evidence(a, v) + oracle_log_evidence(b, v))
    assert len(seen) == 1
    assert_close(seen[0], total, EXACT)
    assert_close(agent.causes["goal"].probs, torch.softmax(torch.full((1, 3), 1 / 3).log() + total, -1), EXACT)


def test_listener_reads_the_evidence_and_sets_the_next_prior():
    """The discrete-model hooks: read l at the window's end, set H_v, and v = σ(ln H_v + l) uses it."""
    calls = []
    new_prior = torch.tensor([0.1, 0.1, 0.8])

    def discrete_model(cause, log_evidence):
        calls.append((int(agent.t), log_evidence.clone()))
        cause.set_prior(new_prior)

    agent = make_agent(window=2, listeners=[discrete_model])
    for obs in observations(4, 1, seed=3):
        agent.step(inputs=obs)
    assert [t for t, _ in calls] == [2, 4]
    assert_close(agent.causes["goal"].probs[0], torch.softmax(new_prior.log() + calls[-1][1][0], -1), EXACT)


def test_log_prior_hook_and_per_agent_priors():
    agent = make_agent(batch=2, window=1)
    log_prior = torch.tensor([[0.7, 0.2, 0.1], [0.1, 0.2, 0.7]]).log()
    agent.causes["goal"].set_prior(log_prior=log_prior)
    agent.step(inputs=observations(1, 2, seed=4)[0])
    assert_close(agent.causes["goal"].probs, torch.softmax(log_prior + agent.causes["goal"].last_evidence, -1), EXACT)


def run(agent: HybridAgent, inputs: list[dict]) -> list[torch.Tensor]:
    out = []
    for obs in inputs:
        agent.step(inputs=obs)
        out.append(torch.cat([agent.units["arm"].mu_x.flatten(1), agent.causes["goal"].probs], -1))
    return out


def test_batch_equals_loop():
    priors = torch.tensor([[0.2, 0.3, 0.5], [0.5, 0.25, 0.25], [1 / 3, 1 / 3, 1 / 3]])
    inputs = observations(9, 3, seed=5)
    batched = make_agent(batch=3, window=3)
    batched.causes["goal"].set_prior(priors)
    together = run(batched, inputs)
    for b in range(3):
        single = make_agent(batch=1, window=3)
        single.causes["goal"].set_prior(priors[b])
        alone = run(single, [{"arm": {"p": o["arm"]["p"][b : b + 1]}} for o in inputs])
        for t in range(9):
            assert_close(together[t][b : b + 1], alone[t], EXACT, msg=f"element {b}, step {t}")


def test_same_inputs_same_run_and_reset_starts_over():
    inputs = observations(10, 2, seed=6)
    agent = make_agent(batch=2, window=3)
    first = run(agent, inputs)
    assert_close(torch.stack(run(make_agent(batch=2, window=3), inputs)), torch.stack(first), EXACT)
    agent.reset()
    assert_close(agent.causes["goal"].probs, torch.full((2, 3), 1 / 3), EXACT)
    assert_close(agent.units["arm"].mu_v[:, 0], torch.full((2, 3), 1 / 3), EXACT)
    assert int(agent.causes["goal"].step_in_window) == 0
    assert_close(torch.stack(run(agent, inputs)), torch.stack(first), EXACT)


def test_checkpoint_mid_window_resumes_exactly():
    inputs = observations(10, 2, seed=7)
    agent = make_agent(batch=2, window=4)
    run(agent, inputs[:5])
    buffer = io.BytesIO()
    torch.save(agent.state_dict(), buffer)
    resumed = make_agent(batch=2, window=4)
    buffer.seek(0)
    resumed.load_state_dict(torch.load(buffer))
    assert_close(torch.stack(run(resumed, inputs[5:])), torch.stack(run(copy.deepcopy(agent), inputs[5:])), EXACT)


def test_stay_intention():
    w, b = stay_intention(3)
    assert_close(w, torch.eye(3).unsqueeze(0), EXACT)
    assert_close(b, torch.zeros(1, 3), EXACT)
    base = Intentions(torch.randn(2, 3, 3, generator=torch.Generator().manual_seed(0)), torch.ones(2, 3), learnable=True)
    x = torch.randn(4, 3, generator=torch.Generator().manual_seed(1))
    last, first = with_stay(base), with_stay(base, first=True)
    assert last.count == first.count == 3 and isinstance(last.weights, torch.nn.Parameter)
    assert_close(last.attractors(x)[:, 2], torch.zeros(4, 3), EXACT)  # f_stay = i_stay(x) − x = 0
    assert_close(first.attractors(x)[:, 0], torch.zeros(4, 3), EXACT)
    assert_close(last.attractors(x)[:, :2], base.attractors(x).detach(), EXACT)


# ---------------------------------------------------------------------- bad input
def test_bad_priors_are_named_and_change_nothing():
    cause = make_agent(batch=2).causes["goal"]
    before = cause.log_prior.clone()
    bad = [
        ({"probs": torch.tensor([0.5, 0.6, 0.1])}, "sum to 1"),
        ({"probs": torch.tensor([0.5, 0.5])}, r"must be \(M,\) = \(3,\)"),
        ({"probs": torch.full((3, 3), 1 / 3)}, r"\(B, M\) = \(2, 3\)"),
        ({"probs": torch.tensor([1.2, -0.1, -0.1])}, ">= 0"),
        ({"probs": torch.tensor([float("nan"), 0.5, 0.5])}, "finite"),
        ({"log_prior": torch.zeros(3)}, "normalised"),
        ({"log_prior": torch.tensor([0.0, float("nan"), 0.0])}, "NaN"),
        ({}, "exactly one"),
        ({"probs": torch.full((3,), 1 / 3), "log_prior": torch.zeros(3)}, "exactly one"),
    ]
    for kwargs, message in bad:
        with pytest.raises(ValueError, match=message):
            cause.set_prior(**kwargs)
        assert_close(cause.log_prior, before, EXACT)
    with pytest.raises(ValueError, match="prior must sum to 1"):
        CategoricalCause("goal", 2, window=3, prior=torch.tensor([0.3, 0.3]))
    with pytest.raises(ValueError, match="log_evidence: expected shape"):
        cause.compare(torch.zeros(2, 4))
    assert_close(cause.probs, torch.full((2, 3), 1 / 3), EXACT)


def test_units_that_do_not_fit_are_refused():
    with pytest.raises(ValueError, match="dynamics must be pcaif.Intentions"):
        HybridUnit(make_unit(dynamics=Attractor(target=1.0)), "goal", posterior_precision=3.0)
    with pytest.raises(ValueError, match="cause_shape"):
        HybridUnit(make_unit(cause_shape=(2,)), "goal", posterior_precision=3.0)
    with pytest.raises(ValueError, match="prior_v"):
        HybridUnit(make_unit(prior_v=Prior(Precision(1.0), mean=torch.zeros(3))), "goal", posterior_precision=3.0)
    with pytest.raises(ValueError, match="posterior_precision must be finite and > 0"):
        HybridUnit(make_unit(), "goal", posterior_precision=0.0)
    with pytest.raises(ValueError, match="posterior_precision must exceed"):
        HybridUnit(make_unit(), "goal", posterior_precision=0.5, reduced_precisions=0.5)
    with pytest.raises(ValueError, match="reduced_precisions of shape"):
        HybridUnit(make_unit(), "goal", posterior_precision=3.0, reduced_precisions=torch.ones(4, 1))


def test_agents_that_do_not_fit_are_refused():
    unit = make_unit()
    hybrid = HybridUnit(unit, "goal", posterior_precision=3.0)
    with pytest.raises(ValueError, match="unknown cause 'goal'"):
        HybridAgent([unit], hybrids=[hybrid], causes=[CategoricalCause("other", 3, window=2)], dt=DT)
    with pytest.raises(ValueError, match="3 intentions but cause 'goal' has 2"):
        HybridAgent([unit], hybrids=[hybrid], causes=[CategoricalCause("goal", 2, window=2)], dt=DT)
    with pytest.raises(ValueError, match="unknown or repeated"):
        HybridAgent([unit], hybrids=[hybrid, hybrid], causes=[CategoricalCause("goal", 3, window=2)], dt=DT)
    with pytest.raises(ValueError, match="batch size 2"):
        HybridAgent([unit], hybrids=[hybrid], causes=[CategoricalCause("goal", 3, window=2, batch_size=2)], dt=DT)


def snapshot(agent: HybridAgent) -> dict:
    return {k: v.clone() for k, v in agent.state_dict().items()}


def test_bad_input_and_divergent_evidence_leave_the_agent_unchanged():
    agent = make_agent(window=3)
    run(agent, observations(2, 1, seed=8))
    before = snapshot(agent)
    bad = {"arm": {"p": torch.full((1, 2, 1), float("nan"))}}
    with pytest.raises(ValueError, match="NaN or Inf"):
        agent.step(inputs=bad)
    for key, value in snapshot(agent).items():
        assert torch.equal(value, before[key]), key
    # a posterior precision so large that P μ'² overflows: the evidence is not finite
    unit = make_unit()
    huge = HybridAgent(
        [unit],
        hybrids=[HybridUnit(unit, "goal", posterior_precision=1e308)],
        causes=[CategoricalCause("goal", 3, window=3)],
        dt=DT,
    )
    huge.units["arm"].mu_x[:, 1] = 10.0  # μ' ≈ 10 after the step: P μ'² = inf
    before = snapshot(huge)
    with pytest.raises(DivergenceError, match="log-evidence"):
        huge.step(inputs=observations(1, 1, seed=9)[0])
    for key, value in snapshot(huge).items():
        assert torch.equal(value, before[key]), key


class FlakyListener(torch.nn.Module):
    """A module listener with state: counts its calls, sets the cause's prior, then raises when ``armed``."""

    def __init__(self):
        super().__init__()
        self.register_buffer("calls", torch.zeros((), dtype=torch.long))
        self.armed = False

    def forward(self, cause: CategoricalCause, log_evidence: torch.Tensor) -> None:
        self.calls += 1
        cause.set_prior(torch.tensor([0.1, 0.1, 0.8]))
        if self.armed:
            raise RuntimeError("listener failed")


def test_a_listener_that_raises_undoes_the_step():
    """Finding 5: a listener raising at a window's end leaves the agent (its units, sensors, causes, evidence,
    window counter and module listeners) as before the step; the retried step gives the run that never failed."""
    inputs = observations(7, 1, seed=10)
    counter = FlakyListener()
    reference = make_agent(window=3, listeners=[counter])
    expected = run(reference, inputs)
    plain = []
    listener = FlakyListener()
    agent = make_agent(window=3, listeners=[lambda cause, evidence: plain.append(1), listener])
    run(agent, inputs[:2])
    before = snapshot(agent)
    listener.armed = True
    with pytest.raises(RuntimeError, match="listener failed"):
        agent.step(inputs=inputs[2])  # the third step ends the window
    after = snapshot(agent)
    assert after.keys() == before.keys()
    for key, value in after.items():
        assert torch.equal(value, before[key]), key
    assert int(agent.causes["goal"].step_in_window) == 2 and int(agent.t) == 2
    listener.armed = False
    resumed = run(agent, inputs[2:])
    assert_close(torch.stack(resumed), torch.stack(expected[2:]), EXACT)
    assert int(listener.calls) == int(counter.calls) == 2 and len(plain) == 3  # the plain one also ran in the failed step
    assert "listener_modules.0.calls" in before  # the module listener's state is the agent's, hence restored
