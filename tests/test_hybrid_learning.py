"""Dirichlet learning of ``A⁽ⁱ⁾`` and ``D`` from the hybrid levels' evidence (issue 15, item 4), float64.

Oracles, plain-Python recomputations that share no code with the batched implementation:

* (a) the closed-form count sum ``pA = pA⁰ + η Σ_τ o_τ ⊗ q(s_τ)``, replayed step by step from what the discrete
  agent was given (its prior ``s_τ``, the levels' evidence ``l_τ``, the cue) and what it inferred (``q(s_τ)``),
  with ``o_τ = σ(ln A_τ s_τ + l_τ)`` for the level and ``A_τ`` the replay's own normalised counts; on a scene
  whose intentions co-occur with the context by a known schedule, the learned ``A`` is that schedule's
  coincidence matrix;
* (b) for a decisive (one-hot) evidence, the ordinary discrete path fed the outcome indices (checked against
  pymdp in ``tests/test_discrete_pymdp.py``); for a soft one, pymdp's ``update_obs_likelihood_dirichlet`` with
  ``categorical_obs=True`` given the cause posterior computed here by enumeration;
* (c) the smoothed first state ``q(s_1 | o_{1:T})`` by enumeration over every state sequence of the forward
  model the agent ran (the policy averages ``Σ_π q(π) B_{π}`` and each step's likelihood
  ``Σ_k A_{ks} e^{l_k} A_touch[o, s]``).
"""

from __future__ import annotations

import itertools

import pytest
import torch

from pcaif import Likelihood, Precision, Unit
from pcaif.discrete import DiscreteAgent, DiscreteModel, DiscreteSettings, Policies
from pcaif.hybrid import HybridAgent, HybridInterface, HybridLevel, HybridLevels, posture_intentions
from tests.common import EXACT, assert_close
from tests.test_hybrid_interface import (
    CONTROLS,
    LINKED,
    MODALITIES,
    predicted_cause,
    random_evidence,
    simplex,
    small_levels,
    small_model,
)

pytestmark = pytest.mark.usefixtures("float64_default")

F64 = torch.float64


# ---------------------------------------------------------------------- (a) a coincidence-counting A, whole loop
DT, PERIOD = 0.1, 10  #: a discrete step every 10 continuous steps
#: Π_x, the precisions of the seen position and velocity, the intentions' k: the belief tracks the hand within a
#: few steps and a period's evidence picks the true intention with σ(l) > 0.99 (with Π_pos = 2 it lags by 0.5)
PI_X, PI_POS, PI_VEL, GAIN = 1.0, 8.0, 8.0, 2.0
TARGETS = (-3.0, 0.0, 3.0)  #: the ``reach`` level's intentions: move the hand to ρ_k
#: how often intention k follows context c (columns), 20 periods a context: the scene's coincidence matrix
SCHEDULE = torch.tensor([[14, 2], [4, 6], [2, 12]])
CUE = 0.99  #: the context is seen through a cue that is right with this probability
ALPHA = 0.1  #: prior counts of every entry of the reach likelihood (a flat, weak prior)
LR_A, LR_D = 0.5, 0.7


class CoincidenceScene:
    """A context ``c`` (seen through a cue) and an intention ``k`` drawn together for each period, in a seeded
    shuffle of :data:`SCHEDULE`; during the period the true hand moves ``x ← x + Δt k (ρ_k − x)``. The agent sees
    its position and velocity (per unit of its time)."""

    def __init__(self, seed: int = 0):
        pairs = [(k, c) for c in range(2) for k in range(3) for _ in range(int(SCHEDULE[k, c]))]
        order = torch.randperm(len(pairs), generator=torch.Generator().manual_seed(seed))
        self.pairs = [pairs[i] for i in order.tolist()]
        self.hand = torch.zeros(1, 1, dtype=F64)
        self.intention, self.context = 0, 0

    def new_period(self, period: int) -> None:
        self.intention, self.context = self.pairs[period]

    def velocity(self) -> torch.Tensor:
        return GAIN * (TARGETS[self.intention] - self.hand)

    def advance(self) -> None:
        self.hand = self.hand + DT * self.velocity()

    def inputs(self) -> dict:
        return {"hand": {"p": torch.stack([self.hand, self.velocity()], 1)}}  # (1, 2 orders, 1)

    def cue(self) -> torch.Tensor:
        return torch.tensor([self.context])


def coincidence_agent(scene: CoincidenceScene) -> HybridAgent:
    """One level ``reach`` (to −1, 0, 1) on a 1-D hand; one discrete factor, the context, redrawn every period
    (``B`` flat); modalities: the reach cause (``A`` learned from ``ALPHA`` counts) and the cue (``A`` known:
    its counts are large, so it barely moves)."""
    levels = HybridLevels(
        [HybridLevel("reach", "hand", posture_intentions(torch.tensor(TARGETS).view(3, 1), gain=GAIN), window=5,
                     posterior_precision=PI_X + PI_VEL)],
        {"hand": (1,)},
    )  # fmt: skip
    hand = Unit(
        "hand", (1,), dynamics=levels.dynamics("hand"), dynamics_precision=Precision(PI_X),
        likelihoods={"p": Likelihood(lambda x, v: x, Precision(torch.tensor([[PI_POS], [PI_VEL]])), linear=True)},
    )  # fmt: skip
    cue = CUE * torch.eye(2) + (1 - CUE) * (1 - torch.eye(2))
    pA = [torch.full((3, 2), ALPHA), 1e4 * cue]
    pD = [torch.ones(2)]
    model = DiscreteModel(None, [torch.full((2, 2, 1), 0.5)], None, None, pA=pA, pD=pD, dtype=F64)
    settings = DiscreteSettings(inference="exact", next_prior="policies", learn_A=True, lr_A=LR_A, learn_D=True, lr_D=LR_D)
    discrete = DiscreteAgent(model, Policies.enumerate([1], 1), ["reach_cause", "cue"], settings=settings)
    interface = HybridInterface(discrete, levels, {"reach": "reach_cause"}, period=PERIOD, observe=lambda: {"cue": scene.cue()})
    return HybridAgent([hand], levels=levels, interface=interface, dt=DT)


def record_discrete_steps(discrete: DiscreteAgent) -> list[dict]:
    """Wrap ``discrete.step``: each call's prior, observation and resulting posterior, cloned."""
    seen, step = [], discrete.step

    def recording(obs):
        prior = [p.clone() for p in discrete.prior]
        out = step(obs)
        seen.append({"prior": prior, "obs": {k: v.clone() for k, v in obs.items()}, "qs": [q.clone() for q in discrete.qs]})
        return out

    discrete.step = recording
    return seen


def replay_counts(seen: list[dict], pA0: list[torch.Tensor], lr: float) -> list[torch.Tensor]:
    """``pA⁰ + η Σ_τ o_τ ⊗ q(s_τ)`` by a plain loop: ``o`` one-hot for the cue, ``σ(ln A_τ s_τ + l_τ)`` for the
    level, ``A_τ`` the normalised counts so far (one factor, so ``q(s)`` is a vector)."""
    counts = [p.clone() for p in pA0]
    for step in seen:
        prior, q = step["prior"][0][0], step["qs"][0][0]
        updates = []
        for m, key in enumerate(["reach_cause", "cue"]):
            o = step["obs"].get(key)
            if o is None:
                updates.append(None)
                continue
            if o.is_floating_point():
                A = counts[m] / counts[m].sum(0, keepdim=True)
                o = torch.softmax(torch.log(A @ prior) + o[0], -1)
            else:
                o = torch.eye(counts[m].shape[0], dtype=F64)[int(o[0])]
            updates.append(lr * o[:, None] * q[None, :])
        counts = [c if u is None else c + u for c, u in zip(counts, updates, strict=True)]
    return counts


def test_a_coincidence_matrix_is_counted_from_the_levels_evidence():
    """(a) After 40 periods the learned ``pA`` of the reach cause is the count sum ``Σ_τ v_τ ⊗ q(s_τ)`` (EXACT),
    and its normalised columns are the scene's coincidence matrix (within 0.02 of the schedule with its
    prior counts); ``reset`` ends the trial and learns ``D`` once."""
    scene = CoincidenceScene(seed=0)
    agent = coincidence_agent(scene)
    discrete = agent.interface.agent
    pA0 = [p[0].clone() for p in discrete.model.pA]
    pD0 = discrete.model.pD[0].clone()
    seen = record_discrete_steps(discrete)
    for period in range(len(scene.pairs)):
        scene.new_period(period)
        for _ in range(PERIOD):
            agent.step(inputs=scene.inputs())
            scene.advance()
    assert len(seen) == 1 + len(scene.pairs)  # the start, then one discrete step at the end of every period
    assert [sorted(s["obs"]) for s in seen[:2]] == [["cue"], ["cue", "reach_cause"]]  # the start has no evidence

    want = replay_counts(seen, pA0, LR_A)
    for m in range(2):
        assert_close(discrete.model.pA[m][0], want[m], EXACT, msg=f"pA[{m}]")
    assert_close(discrete.model.A[0][0], discrete.model.pA[0][0] / discrete.model.pA[0][0].sum(0), EXACT)

    # the evidence alone (σ(l)) is decisive and the cue reliable, so the counts are the schedule's coincidences
    alone = torch.stack([torch.softmax(s["obs"]["reach_cause"][0], -1) for s in seen[1:]])  # (periods, 3)
    assert (alone.max(-1).values > 0.99).all()
    assert alone.argmax(-1).tolist() == [k for k, _ in scene.pairs]
    counted = torch.zeros(3, 2, dtype=F64)
    for k, c in scene.pairs:
        counted[k, c] += 1
    coincidence = (ALPHA + LR_A * counted) / (3 * ALPHA + LR_A * counted.sum(0))
    assert (discrete.model.A[0][0] - coincidence).abs().max() < 0.02
    truth = SCHEDULE.to(F64) / SCHEDULE.sum(0)
    assert (discrete.model.A[0][0] - truth).abs().max() < 0.05
    assert (torch.full((3, 2), 1 / 3, dtype=F64) - truth).abs().max() > 0.35  # where it started

    # a trial ends at reset: pD grows by η_D once (the smoothed first state sums to 1), the prior is the new D
    agent.reset()
    assert_close(discrete.model.pD[0].sum(), pD0.sum() + LR_D, EXACT)
    assert_close(discrete.prior[0], discrete.model.D[0], EXACT)
    agent.reset()  # nothing more to learn from an empty trial
    assert_close(discrete.model.pD[0].sum(), pD0.sum() + LR_D, EXACT)


# ---------------------------------------------------------------------- (b) consistency with the discrete path
def learner(batch: int, learn_D: bool = False, lr_A: float = 0.7, concentration: float = 4.0):
    """The three-level interface of tests/test_hybrid_interface.py over a model with Dirichlet counts."""
    base = small_model(0)
    pA = [concentration * a[0] for a in base.A]
    model = DiscreteModel(None, base.B, base.C, base.D, pA=pA, dtype=F64)
    settings = DiscreteSettings(gamma=2.0, inference="exact", next_prior="policies", learn_A=True, lr_A=lr_A)
    agent = DiscreteAgent(model, Policies.enumerate(list(CONTROLS), 2), MODALITIES, settings=settings, batch_size=batch)
    return agent


def test_decisive_evidence_learns_as_the_outcome_index():
    """(b) With ``l = 60·onehot(k)``, ``v = σ(ln A s + l)`` is one-hot to 1e-26 and the interface learns exactly
    what the discrete agent learns from the outcome indices ``k`` (its one-hot path)."""
    touch = torch.tensor([1, 0, 1])
    levels = small_levels(3)
    interface = HybridInterface(learner(3), levels, LINKED, period=5, observe=lambda: {"touch": touch})
    twin = learner(3)
    interface.start(levels)
    twin.step({"touch": touch})
    gen = torch.Generator().manual_seed(7)
    for _ in range(3):
        picks = {name: torch.randint(0, levels.counts[i], (3,), generator=gen) for i, name in enumerate(levels.names)}
        evidence = torch.zeros_like(levels.accumulated)
        for i, name in enumerate(levels.names):
            evidence[torch.arange(3), i, picks[name]] = 60.0
        levels.accumulated = evidence
        interface.step(levels)
        twin.step({"touch": touch, **{LINKED[name]: k for name, k in picks.items()}})
        for m, key in enumerate(MODALITIES):
            assert_close(interface.agent.model.pA[m], twin.model.pA[m], EXACT, msg=key)
        for q, w in zip(interface.agent.qs, twin.qs, strict=True):
            assert_close(q, w, EXACT)


def test_soft_outcomes_learn_as_pymdp_with_categorical_observations():
    """(b) A random (soft) evidence: the counts after one discrete step are pymdp's
    ``update_obs_likelihood_dirichlet(..., categorical_obs=True)`` given ``v`` by enumeration, the one-hot
    touch and the posterior marginals (pymdp's ``A_dependencies``: every modality on all three factors)."""
    pytest.importorskip("pymdp")
    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    from pymdp.learning import update_obs_likelihood_dirichlet

    touch = torch.tensor([1, 0, 1])
    levels = small_levels(3)
    interface = HybridInterface(learner(3), levels, LINKED, period=5, observe=lambda: {"touch": touch})
    interface.start(levels)
    model = interface.agent.model
    prior = [p.clone() for p in interface.agent.prior]
    pA_before = [p.clone() for p in model.pA]
    evidence = random_evidence(levels, seed=1)
    v = {name: predicted_cause(model, prior, LINKED[name], evidence[:, i, : levels.counts[i]])
         for i, name in enumerate(levels.names)}  # fmt: skip
    assert min(x.max(-1).values.min().item() for x in v.values()) < 0.9  # soft, not one-hot
    levels.accumulated = evidence.clone()
    interface.step(levels)
    outcomes = {LINKED[name]: x for name, x in v.items()}
    outcomes["touch"] = torch.nn.functional.one_hot(touch, 2).to(F64)
    for b in range(3):
        qA, _ = update_obs_likelihood_dirichlet(
            [jnp.asarray(p[b].numpy()) for p in pA_before],
            [jnp.asarray(p[b].numpy()) for p in pA_before],
            [jnp.asarray(outcomes[key][b : b + 1].numpy()) for key in MODALITIES],
            [jnp.asarray(q[b : b + 1].numpy()) for q in interface.agent.qs],
            A_dependencies=[[0, 1, 2]] * len(MODALITIES),
            categorical_obs=True,
            num_obs=list(model.num_obs),
            lr=0.7,
        )
        for m, key in enumerate(MODALITIES):
            assert_close(model.pA[m][b], torch.as_tensor(jax.device_get(qA[m]).copy()), EXACT, msg=f"{key}, agent {b}")


# ---------------------------------------------------------------------- (c) D
D_STATES, D_CONTROLS = 3, 2


def d_learner(lr_D: float = 0.7):
    """One factor (3 states, 2 controls: the policy average mixes two ``B``), a linked cause (2 intentions, a
    stochastic ``A``) and touch; ``D`` learned from counts ``2 D``."""
    gen = torch.Generator().manual_seed(11)
    A = [simplex(gen, 2, D_STATES), simplex(gen, 2, D_STATES)]
    B = [simplex(gen, D_STATES, D_STATES, D_CONTROLS)]
    C = [torch.zeros(2, dtype=F64), torch.tensor([0.0, 1.5], dtype=F64)]
    pD = [2.0 * simplex(gen, D_STATES)]
    model = DiscreteModel(A, B, C, None, pD=pD, dtype=F64)
    settings = DiscreteSettings(gamma=3.0, inference="exact", next_prior="policies", learn_D=True, lr_D=lr_D)
    return DiscreteAgent(model, Policies.enumerate([D_CONTROLS], 2), ["cause", "touch"], settings=settings, batch_size=2)


def d_levels(batch: int) -> HybridLevels:
    spec = HybridLevel("goal", "u", posture_intentions(torch.zeros(2, 1)), window=2, posterior_precision=1.0)
    return HybridLevels([spec], {"u": (1,)}, batch_size=batch)


def smoothed_first_state(model, D, steps: list[dict], transitions: list[torch.Tensor]) -> torch.Tensor:
    """``q(s_1 | o_{1:T})`` ``(B, S)`` by enumeration of every sequence ``s_{1:T}`` under the given transitions."""
    A_cause, A_touch = model.A[0][0], model.A[1][0]
    batch = D.shape[0]
    out = torch.zeros(batch, D_STATES, dtype=F64)
    for b in range(batch):
        for seq in itertools.product(range(D_STATES), repeat=len(steps)):
            p = D[b, seq[0]].item()
            for t, s in enumerate(seq):
                p *= A_touch[int(steps[t]["touch"][b]), s].item()
                if "cause" in steps[t]:
                    p *= sum(A_cause[k, s].item() * torch.exp(steps[t]["cause"][b, k]).item() for k in range(2))
                if t > 0:
                    p *= transitions[t - 1][b, s, seq[t - 1]].item()
            out[b, seq[0]] += p
    return out / out.sum(-1, keepdim=True)


def test_D_learns_the_first_state_smoothed_through_the_policy_averages():
    """(c) A trial of one start and four periods, then ``end_trial``: ``pD ← pD + η_D q(s_1 | o_{1:5})`` with the
    enumerated smoothing through ``Σ_π q(π) B_{π,1}``; the chosen action's ``B_u`` instead would differ; the next
    trial starts from the new ``D``; the trial is forgotten."""
    touches = [torch.tensor([0, 1]), torch.tensor([1, 1]), torch.tensor([0, 0]), torch.tensor([1, 0]), torch.tensor([1, 1])]
    current = {"touch": touches[0]}
    agent = d_learner()
    levels = d_levels(2)
    interface = HybridInterface(agent, levels, {"goal": "cause"}, period=3, observe=lambda: {"touch": current["touch"]})
    model = agent.model
    D0, pD0 = model.D[0].expand(2, -1).clone(), model.pD[0].clone()
    B = model.B[0][0]  # (S', S, U)
    steps, averages, chosen = [], [], []
    gen = torch.Generator().manual_seed(3)
    for t, touch in enumerate(touches):
        current["touch"] = touch
        if t == 0:
            interface.start(levels)
            steps.append({"touch": touch})
        else:
            evidence = 1.5 * torch.randn(levels.accumulated.shape, generator=gen, dtype=F64)
            levels.accumulated = evidence
            interface.step(levels)
            steps.append({"touch": touch, "cause": evidence[:, 0]})
        first = agent.policies.actions[:, 0, 0]  # (P,)
        averages.append(sum(agent.q_pi[:, p, None, None] * B[:, :, int(u)] for p, u in enumerate(first)))  # (B, S', S)
        chosen.append(B[:, :, agent.action[:, 0]].permute(2, 0, 1))
    want = smoothed_first_state(model, D0, steps, averages[:-1])
    by_action = smoothed_first_state(model, D0, steps, chosen[:-1])
    assert (want - by_action).abs().max() > 1e-3  # the choice of transitions matters here
    interface.end_trial()
    assert_close(model.pD[0], pD0 + 0.7 * want, EXACT)
    assert_close(model.D[0], model.pD[0] / model.pD[0].sum(-1, keepdim=True), EXACT)
    learned = model.pD[0].clone()
    interface.end_trial()  # the trial was forgotten: nothing more is learned
    assert_close(model.pD[0], learned, EXACT)
    interface.reset()
    assert_close(agent.prior[0], model.D[0].expand(2, -1), EXACT)  # the next trial starts from the new D
    interface.start(levels)
    expected = smoothed_first_state(model, model.D[0].expand(2, -1), [{"touch": current["touch"]}], [])
    assert_close(agent.qs[0], expected, EXACT)


def test_habit_a_repeated_first_state_sharpens_D():
    """(c) Habits: trials whose first discrete step always sees the touch of state 2's likelihood pull ``D``
    toward the states that explain it, monotonically, by ``η_D`` a trial."""
    agent = d_learner(lr_D=1.0)
    levels = d_levels(2)
    interface = HybridInterface(agent, levels, {"goal": "cause"}, period=3, observe=lambda: {"touch": torch.tensor([1, 1])})
    A_touch = agent.model.A[1][0]
    likely = int(A_touch[1].argmax())
    mass = [agent.model.D[0][0, likely].item()]
    totals = [agent.model.pD[0].sum(-1)]
    for _ in range(6):
        interface.start(levels)
        interface.reset()
        mass.append(agent.model.D[0][0, likely].item())
        totals.append(agent.model.pD[0].sum(-1))
    assert all(b > a for a, b in zip(mass, mass[1:], strict=False))
    for a, b in zip(totals, totals[1:], strict=False):
        assert_close(b, a + 1.0, EXACT)


# ---------------------------------------------------------------------- (d) bad input
@pytest.mark.parametrize("field", ["lr_A", "lr_D"])
@pytest.mark.parametrize("value", [-0.1, float("nan"), float("inf"), "1", True])
def test_bad_learning_rates_are_named(field, value):
    base = small_model(0)
    with pytest.raises(ValueError, match=f"{field} must be a finite number >= 0"):
        DiscreteAgent(base, Policies.enumerate(list(CONTROLS), 1), MODALITIES, settings=DiscreteSettings(**{field: value}))


def test_learning_needs_counts_and_trials_end_outside_observe():
    base = small_model(0)
    policies = Policies.enumerate(list(CONTROLS), 1)
    with pytest.raises(ValueError, match="learn_A needs a model built with pA"):
        DiscreteAgent(base, policies, MODALITIES, settings=DiscreteSettings(learn_A=True, next_prior="policies"))
    with pytest.raises(ValueError, match="learn_D needs a model built with pD"):
        DiscreteAgent(base, policies, MODALITIES, settings=DiscreteSettings(learn_D=True, next_prior="policies"))
    levels = small_levels(1)
    flags = {"touch": torch.tensor([0]), "new_trial": torch.tensor([True])}
    interface = HybridInterface(learner(1), levels, LINKED, period=5, observe=lambda: flags)
    counts = [p.clone() for p in interface.agent.model.pA]
    with pytest.raises(ValueError, match="observe\\(\\) gave 'new_trial': a trial of a hybrid run ends with interface.end_trial"):
        interface.start(levels)
    for p, q in zip(interface.agent.model.pA, counts, strict=True):
        assert torch.equal(p, q)  # nothing was learned
