"""One factorised discrete model over many hybrid levels (fig:interface): exact Bayes, replanning, bad input.

Oracles (float64), plain-Python enumerations that share no code with the batched implementation:

* exact Bayes over the joint of the discrete state and every level's cause, ``(s¹, s², s³, v⁽¹⁾, v⁽²⁾, v⁽³⁾)``:
  ``p ∝ Π_f prior_f(s^f) Π_i A⁽ⁱ⁾[v⁽ⁱ⁾, s] e^{l⁽ⁱ⁾[v⁽ⁱ⁾]} A_touch[o, s]``, with stochastic (non-one-hot) ``A⁽ⁱ⁾``
  that depend on several factors; its marginals are the discrete posterior (EXACT, 1e-10: the two sums
  differ by rounding only);
* the policy average ``Σ_π q(π) Π_f B_f[:, :, π_f] q_f`` by a loop over the policies;
* the posterior of one level's cause from the discrete prior and that level's evidence, ``Σ_s p(s) A[v, s] e^{l_v}``.

The replanning test runs the whole loop (continuous levels, discrete steps) on a scripted scene: a ball that
moves from the left to the right changes the discrete belief and the plan.
"""

from __future__ import annotations

import itertools

import pytest
import torch

from pcaif import Likelihood, Precision, Unit
from pcaif.discrete import DiscreteAgent, DiscreteModel, DiscreteSettings, Policies
from pcaif.hybrid import HybridAgent, HybridInterface, HybridLevel, HybridLevels, posture_intentions
from tests.common import EXACT, assert_close

pytestmark = pytest.mark.usefixtures("float64_default")

F64 = torch.float64
NAN = float("nan")
STATES = (2, 2, 2)  #: hand position {free, at ball} × hand {open, closed} × ball {placed, picked}
CONTROLS = (2, 2, 1)  #: position {stay, to ball}, hand {open, close}, the ball's state is not controlled
LINKED = {"ext": "ext_cause", "int": "int_cause", "wrist": "wrist_cause"}  #: level → modality
COUNTS = {"ext": 2, "int": 3, "wrist": 2}  #: intentions of each level (outcomes of its A⁽ⁱ⁾)
MODALITIES = ["ext_cause", "int_cause", "touch", "wrist_cause"]


def simplex(gen, *shape) -> torch.Tensor:
    """Random distributions along the first axis, at least 0.05 before normalising (stochastic, never one-hot)."""
    x = torch.rand(*shape, generator=gen, dtype=F64).square() + 0.05
    return x / x.sum(0, keepdim=True)


def small_model(seed: int = 0) -> DiscreteModel:
    gen = torch.Generator().manual_seed(seed)
    outcomes = {"ext_cause": 2, "int_cause": 3, "touch": 2, "wrist_cause": 2}
    A = [simplex(gen, outcomes[m], *STATES) for m in MODALITIES]
    B = [simplex(gen, s, s, u) for s, u in zip(STATES, CONTROLS, strict=True)]
    C = [torch.zeros(2, dtype=F64), torch.zeros(3, dtype=F64), torch.tensor([0.0, 2.0], dtype=F64), torch.zeros(2, dtype=F64)]
    D = [simplex(gen, s) for s in STATES]
    return DiscreteModel(A, B, C, D, dtype=F64)


def small_levels(batch: int) -> HybridLevels:
    """Three levels (any units: the interface reads only their counts, priors and evidence)."""
    specs = [
        HybridLevel(name, f"u_{name}", posture_intentions(torch.zeros(m, 1)), window=2, posterior_precision=1.0)
        for name, m in COUNTS.items()
    ]
    return HybridLevels(specs, {f"u_{name}": (1,) for name in COUNTS}, batch_size=batch)


def small_interface(batch: int, touch: torch.Tensor, inference: str = "exact", seed: int = 0):
    model = small_model(seed)
    settings = DiscreteSettings(gamma=2.0, inference=inference, next_prior="policies")
    agent = DiscreteAgent(model, Policies.enumerate(list(CONTROLS), 2), MODALITIES, settings=settings, batch_size=batch)
    levels = small_levels(batch)
    return HybridInterface(agent, levels, LINKED, period=5, observe=lambda: {"touch": touch}), levels


def random_evidence(levels: HybridLevels, seed: int) -> torch.Tensor:
    """``l`` ``(B, Lv, M)``, large enough to matter, 0 on the padding."""
    gen = torch.Generator().manual_seed(seed)
    evidence = 2.0 * torch.randn(levels.accumulated.shape, generator=gen, dtype=F64)
    return evidence.masked_fill(~levels.intention_mask, 0.0)


def enumerate_posterior(model, prior, evidence, touch, power: float = 1.0) -> list[torch.Tensor]:
    """Exact marginals of ``s`` from the joint over ``(s, v⁽ext⁾, v⁽int⁾, v⁽wrist⁾)`` (``power`` 2: the evidence twice)."""
    batch = prior[0].shape[0]
    A = {m: model.A[k][0] for k, m in enumerate(MODALITIES)}
    out = [torch.zeros(batch, s, dtype=F64) for s in STATES]
    for b in range(batch):
        for s in itertools.product(*[range(n) for n in STATES]):
            weight = 1.0
            for f, sf in enumerate(s):
                weight *= prior[f][b, sf].item()
            weight *= A["touch"][(int(touch[b]), *s)].item()
            for i, name in enumerate(LINKED):  # Σ over each level's cause
                total = 0.0
                for v in range(COUNTS[name]):
                    total += A[LINKED[name]][(v, *s)].item() * torch.exp(power * evidence[b, i, v]).item()
                weight *= total
            for f, sf in enumerate(s):
                out[f][b, sf] += weight
    return [q / q.sum(-1, keepdim=True) for q in out]


def predicted_cause(model, prior, modality: str, evidence=None) -> torch.Tensor:
    """``p(v = k) ∝ Σ_s Π_f prior_f(s^f) A[k, s] e^{l_k}`` by enumeration: ``(B, O)``."""
    A = model.A[MODALITIES.index(modality)][0]
    batch = prior[0].shape[0]
    out = torch.zeros(batch, A.shape[0], dtype=F64)
    for b in range(batch):
        for s in itertools.product(*[range(n) for n in STATES]):
            p = 1.0
            for f, sf in enumerate(s):
                p *= prior[f][b, sf].item()
            for k in range(A.shape[0]):
                out[b, k] += p * A[(k, *s)].item() * (1.0 if evidence is None else torch.exp(evidence[b, k]).item())
    return out / out.sum(-1, keepdim=True)


def test_every_levels_evidence_enters_the_discrete_posterior_once():
    """(b) q(s_τ) after a discrete step = exact Bayes over the joint of s and all three causes."""
    touch = torch.tensor([1, 0, 1])
    interface, levels = small_interface(3, touch)
    interface.start(levels)
    prior = [p.clone() for p in interface.agent.prior]  # the policy-averaged prediction of s_τ
    evidence = random_evidence(levels, seed=1)
    levels.accumulated = evidence.clone()
    interface.step(levels)
    want = enumerate_posterior(interface.agent.model, prior, evidence, touch)
    for f in range(3):
        assert_close(interface.agent.qs[f], want[f], EXACT, msg=f"factor {f}")
    twice = enumerate_posterior(interface.agent.model, prior, evidence, touch, power=2.0)
    assert max((t - q).abs().max().item() for t, q in zip(twice, want, strict=True)) > 0.02  # a double count would show


def test_the_mean_field_posterior_is_not_exact_for_multi_factor_likelihoods():
    """Why the interface asks for ``inference="exact"``: the mean-field fixed point misses the oracle here."""
    touch = torch.tensor([1, 0, 1])
    interface, levels = small_interface(3, touch, inference="mean_field")
    interface.start(levels)
    prior = [p.clone() for p in interface.agent.prior]
    evidence = random_evidence(levels, seed=1)
    levels.accumulated = evidence.clone()
    interface.step(levels)
    want = enumerate_posterior(interface.agent.model, prior, evidence, touch)
    assert max((q - w).abs().max().item() for q, w in zip(interface.agent.qs, want, strict=True)) > 1e-4


def test_the_next_period_starts_from_the_policy_average_without_the_old_evidence():
    """After a step, ``H⁽ⁱ⁾ = A⁽ⁱ⁾ s_{τ+1}``, ``s_{τ+1} = Σ_π q(π) B_π q(s_τ)``, ``l = 0`` and ``v = H``; a later
    comparison is ``σ(ln A s_{τ+1} + l')``, the exact posterior of the cause from that prior and the new ``l'``."""
    touch = torch.tensor([0, 1])
    interface, levels = small_interface(2, touch)
    interface.start(levels)
    old = random_evidence(levels, seed=2)
    levels.accumulated = old.clone()
    interface.step(levels)
    agent, model = interface.agent, interface.agent.model
    average = [torch.zeros(2, s, dtype=F64) for s in STATES]
    for p, actions in enumerate(agent.policies.actions):
        for f in range(3):
            transition = model.B[f][0][:, :, int(actions[0, f])]  # (S', S)
            average[f] += agent.q_pi[:, p : p + 1] * (agent.qs[f] @ transition.T)
    for f in range(3):
        assert_close(agent.prior[f], average[f], EXACT, msg=f"policy average, factor {f}")
    assert (levels.accumulated == 0).all() and (levels.step_in_window == 0).all()
    new = random_evidence(levels, seed=3)
    for i, (name, modality) in enumerate(LINKED.items()):
        m = COUNTS[name]
        prior_v = predicted_cause(model, average, modality)
        assert_close(levels.probs_of(name), prior_v, EXACT, msg=f"{name}: v = A s at the period start")
        double = torch.softmax(prior_v.log() + old[:, i, :m], -1)  # l_τ added again to ln A s_{τ+1}
        assert (double - prior_v).abs().max() > 0.02
    levels.accumulated = new.clone()
    levels.compare(torch.ones(levels.count, dtype=torch.bool))
    for i, (name, modality) in enumerate(LINKED.items()):
        m = COUNTS[name]
        assert_close(levels.probs_of(name), predicted_cause(model, average, modality, new[:, i, :m]), EXACT, msg=name)


def test_exact_posterior_is_bayes_over_the_joint_and_its_free_energy_the_surprise():
    from pcaif.discrete.inference import exact_posterior, log_likelihood

    model = small_model(seed=4)
    gen = torch.Generator().manual_seed(5)
    prior = [simplex(gen, s, 2).T.contiguous() for s in STATES]
    evidence = [
        torch.randn(2, 2, generator=gen, dtype=F64),
        None,
        torch.tensor([1, 0]),
        torch.randn(2, 2, generator=gen, dtype=F64),
    ]
    ll = log_likelihood(model, evidence, 2)
    qs, complexity, inaccuracy = exact_posterior(ll, prior)
    for b in range(2):
        weights = {}
        for s in itertools.product(*[range(n) for n in STATES]):
            w = torch.exp(ll[(b, *s)]).item()
            for f, sf in enumerate(s):
                w *= prior[f][b, sf].item()
            weights[s] = w
        total = sum(weights.values())
        for f in range(3):
            want = torch.tensor([sum(w for s, w in weights.items() if s[f] == k) / total for k in range(STATES[f])], dtype=F64)
            assert_close(qs[f][b], want, EXACT)
        assert_close(complexity[b] + inaccuracy[b], -torch.log(torch.tensor(total, dtype=F64)), EXACT)


# ---------------------------------------------------------------------- (c) replanning in the whole loop
LEFT, RIGHT = (-1.0, 0.0), (1.0, 0.0)
PERIOD, STEPS, MOVE = 10, 200, 100  #: a discrete step every 10 continuous steps; the ball moves at 100–120


class Scene:
    """The scripted process: a ball at LEFT that moves to RIGHT between steps ``MOVE`` and ``MOVE + 20`` (0.1 a
    step), and a true hand that follows the agent's hand belief (a servo, half the gap a step); the hand touches
    the ball within 0.3. The agent sees both positions and velocities (velocities per unit of its time, dt 0.1)."""

    def __init__(self, batch: int):
        self.t, self.batch = 0, batch
        self.hand = torch.zeros(batch, 2, dtype=F64)
        self.hand_velocity = torch.zeros(batch, 2, dtype=F64)
        self.ball = torch.tensor(LEFT, dtype=F64).expand(batch, 2).clone()
        self.ball_velocity = torch.zeros(batch, 2, dtype=F64)

    def advance(self, hand_belief: torch.Tensor) -> None:
        self.t += 1
        self.ball_velocity = torch.zeros_like(self.ball)
        if MOVE <= self.t < MOVE + 20:
            self.ball_velocity[:, 0] = 0.1
        self.ball = self.ball + self.ball_velocity
        self.hand_velocity = 0.5 * (hand_belief - self.hand)
        self.hand = self.hand + self.hand_velocity

    def touch(self) -> torch.Tensor:
        return ((self.hand - self.ball).norm(dim=-1) < 0.3).long()

    def inputs(self) -> dict:
        return {
            "hand": {"p": torch.stack([self.hand, self.hand_velocity / DT], 1)},
            "ball": {"p": torch.stack([self.ball, self.ball_velocity / DT], 1)},
        }


DT = 0.1
PI_X, PI_POS, PI_VEL = 1.0, 2.0, 4.0  #: Π_x of both units, the precisions of the seen positions and velocities
GAIN = 2.0  #: the intentions' k: a reach takes about a discrete step (10 steps of dt 0.1)


def replanning_model() -> DiscreteModel:
    """States hand {home, left, right} × ball {left, right}; outcomes: the ``reach`` cause (stay, to left, to right)
    from the hand's state, the ``where`` cause (at left, at right) from the ball's, and touch (hand and ball on the
    same side). The hand is controlled (stay, go left, go right: succeeds with 0.95), the ball sticks (0.95)."""
    eye3, eye2 = torch.eye(3), torch.eye(2)
    A_reach = (0.925 * eye3 + 0.025).unsqueeze(-1).expand(3, 3, 2)  # (intention, hand, ball), 0.95 on the diagonal
    A_where = (0.9 * eye2 + 0.05).unsqueeze(1).expand(2, 3, 2)  # (cause, hand, ball)
    touching = torch.tensor([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])  # hand left & ball left, or right & right
    A_touch = torch.stack([0.95 - 0.9 * touching, 0.05 + 0.9 * touching])  # (2, 3, 2)
    B_hand = torch.zeros(3, 3, 3)
    for u in range(3):
        for s in range(3):
            B_hand[s if u == 0 else u, s, u] += 0.95
            B_hand[s, s, u] += 0.05
    B_ball = (0.9 * eye2 + 0.05).unsqueeze(-1)
    C = [torch.zeros(3), torch.zeros(2), torch.tensor([0.0, 4.0])]
    D = [torch.tensor([1.0, 0.0, 0.0]), torch.tensor([0.5, 0.5])]
    return DiscreteModel([A_reach, A_where, A_touch], [B_hand, B_ball], C, D, dtype=F64)


def replanning_agent(scene: Scene) -> HybridAgent:
    """Levels ``reach`` on the hand (stay, to left, to right) and ``where`` on the ball (at left, at right) under
    :func:`replanning_model`; touch is an ordinary discrete outcome."""
    batch = scene.batch
    reach = posture_intentions(torch.tensor([[NAN, NAN], LEFT, RIGHT]), gain=GAIN)
    where = posture_intentions(torch.tensor([LEFT, RIGHT]), gain=GAIN)
    levels = HybridLevels(
        [
            HybridLevel("reach", "hand", reach, window=5, posterior_precision=PI_X + PI_VEL),
            HybridLevel("where", "ball", where, window=PERIOD, posterior_precision=PI_X + PI_VEL),
        ],
        {"hand": (2,), "ball": (2,)},
        batch_size=batch,
    )
    seen = torch.tensor([[PI_POS], [PI_VEL]])  # (orders, 1): position and velocity

    def unit(name, init):
        return Unit(
            name, (2,), init_state=torch.tensor(init), dynamics=levels.dynamics(name), dynamics_precision=Precision(PI_X),
            likelihoods={"p": Likelihood(lambda x, v: x, Precision(seen), linear=True)}, batch_size=batch,
        )  # fmt: skip

    settings = DiscreteSettings(gamma=4.0, inference="exact", next_prior="policies")
    discrete = DiscreteAgent(
        replanning_model(),
        Policies.enumerate([3, 1], 2),
        ["reach_cause", "where_cause", "touch"],
        settings=settings,
        batch_size=batch,
    )
    links = {"reach": "reach_cause", "where": "where_cause"}
    interface = HybridInterface(discrete, levels, links, period=PERIOD, observe=lambda: {"touch": scene.touch()})
    return HybridAgent([unit("hand", (0.0, 0.0)), unit("ball", LEFT)], levels=levels, interface=interface, dt=DT)


def test_a_moved_ball_changes_the_plan():
    """(c) the planner replans every τ: the ball's evidence moves q(ball) from left to right, the plan (the
    probability of "go right", the predicted hand state) changes within two discrete steps, and the hand follows."""
    scene = Scene(batch=2)
    agent = replanning_agent(scene)
    discrete = agent.interface.agent
    first_action = torch.nn.functional.one_hot(discrete.policies.actions[:, 0, 0], 3).to(F64)  # (P, 3)
    history = {}  # step → (q(ball = right), P(first action), predicted hand state, true hand), after each discrete step
    plan, replans = discrete.policies.actions[discrete.q_pi.argmax(-1), 1], torch.zeros(2, dtype=torch.long)
    at_move = replans
    for t in range(1, STEPS + 1):
        agent.step(inputs=scene.inputs())
        scene.advance(agent.units["hand"].mu_x[:, 0])
        if t % PERIOD == 0:  # a replan: the controls chosen now are not those the last best policy planned for now
            replans += (discrete.action != plan).any(-1).long()
            plan = discrete.policies.actions[discrete.q_pi.argmax(-1), 1]
            at_move = replans.clone() if t == MOVE else at_move
            history[t] = (
                discrete.qs[1][:, 1].clone(),
                discrete.q_pi @ first_action,
                discrete.prior[0].clone(),
                scene.hand.clone(),
            )
    q_right, go, hand_next, hand = history[MOVE]  # the last discrete step before the ball moves
    assert (q_right < 0.01).all() and (go[:, 2] < 0.01).all() and (hand_next[:, 1] > 0.95).all()  # planned: stay left
    assert ((hand - torch.tensor(LEFT, dtype=F64)).norm(dim=-1) < 0.3).all()  # touching the ball at the left
    replanned = [t for t in history if t > MOVE and (history[t][1][:, 2] > 0.9).all()]
    assert replanned and replanned[0] <= MOVE + 2 * PERIOD  # "go right" within two discrete steps of the move
    q_right, go, hand_next, hand = history[STEPS]
    assert (q_right > 0.99).all() and (go[:, 1] < 0.01).all() and (hand_next[:, 2] > 0.95).all()
    assert ((hand - torch.tensor(RIGHT, dtype=F64)).norm(dim=-1) < 0.3).all()  # and the hand followed it
    assert int(discrete.t) == STEPS // PERIOD + 1  # the start and one discrete step a period
    assert torch.equal(agent.interface.replans, replans) and (replans > at_move).all()  # the move changed the plan


def test_a_linked_levels_evidence_spans_the_period_across_its_windows():
    """In the running agent, the discrete step gets ``l = Σ_t Δt L_t`` over the whole period (10 steps), though
    ``reach`` compares every 5 steps (``v ← σ(ln A s + l)`` mid-period, with ``l`` kept); ``L_t`` recomputed here
    from the stored beliefs after each step and the ``v`` before it (its closed form: ``test_hybrid_levels``)."""
    scene = Scene(batch=2)
    agent = replanning_agent(scene)
    levels, discrete = agent.levels, agent.interface.agent
    seen = []
    step = discrete.step
    discrete.step = lambda obs: (seen.append({k: v.clone() for k, v in obs.items()}), step(obs))[1]
    agent.step(inputs=scene.inputs())  # the start (touch only), then step 1
    scene.advance(agent.units["hand"].mu_x[:, 0])
    expected = agent.dt * levels.log_evidence(agent.units, None, levels.probs)  # v did not change at step 1
    log_prior = levels.log_prior.clone()
    for t in range(2, PERIOD + 1):
        probs = levels.probs.clone()
        agent.step(inputs=scene.inputs())
        scene.advance(agent.units["hand"].mu_x[:, 0])
        expected = expected + agent.dt * levels.log_evidence(agent.units, None, probs)  # at the stored new beliefs
        if t == 5:  # reach's window: v from the prior and the evidence so far, l kept
            assert_close(levels.probs[:, 0], torch.softmax(log_prior[:, 0] + expected[:, 0], -1), EXACT)
            assert_close(levels.accumulated, expected, EXACT)
    assert [sorted(o) for o in seen] == [["touch"], ["reach_cause", "touch", "where_cause"]]
    assert_close(seen[1]["reach_cause"], expected[:, 0], EXACT)
    assert_close(seen[1]["where_cause"], expected[:, 1, :2], EXACT)
    assert (levels.accumulated == 0).all()  # the next period starts without it


def test_same_scene_same_run_and_reset_starts_over():
    """Seeded determinism: a second agent, and the same agent after ``reset``, repeat the run bit for bit."""

    def run(agent, scene, steps=25):
        for _ in range(steps):
            agent.step(inputs=scene.inputs())
            scene.advance(agent.units["hand"].mu_x[:, 0])
        return agent.levels.probs.clone(), agent.interface.agent.q_pi.clone(), agent.units["hand"].mu_x.clone()

    scene = Scene(batch=2)
    agent = replanning_agent(scene)
    first = run(agent, scene)
    again = Scene(batch=2)
    for a, b in zip(first, run(replanning_agent(again), again), strict=True):
        assert torch.equal(a, b)
    agent.reset()
    assert not bool(agent.interface.started) and int(agent.interface.agent.t) == 0
    assert (agent.levels.accumulated == 0).all()
    fresh = Scene(batch=2)
    agent.interface.observe = lambda: {"touch": fresh.touch()}
    for a, b in zip(first, run(agent, fresh), strict=True):
        assert torch.equal(a, b)


# ---------------------------------------------------------------------- (d) bad input
def test_bad_links_and_settings_are_named():
    model = small_model()
    levels = small_levels(1)
    policies = Policies.enumerate(list(CONTROLS), 1)
    agent = DiscreteAgent(model, policies, MODALITIES, settings=DiscreteSettings(next_prior="policies"))
    cases = [
        (
            {"ext": "int_cause"},
            "level 'ext' has 2 intentions but modality 'int_cause' \\(A\\[1\\], shape \\(1, 3, 2, 2, 2\\)\\) has 3 outcomes",
        ),
        ({"nope": "ext_cause"}, "unknown level 'nope'"),
        ({"ext": "nope"}, "level 'ext' -> unknown modality 'nope'"),
        ({"ext": "ext_cause", "wrist": "ext_cause"}, "each modality can feed one level"),
        ({}, "at least one level"),
    ]
    for links, match in cases:
        with pytest.raises(ValueError, match=match):
            HybridInterface(agent, levels, links, period=5)
    with pytest.raises(ValueError, match="period must be an integer >= 1"):
        HybridInterface(agent, levels, LINKED, period=0)
    plain = DiscreteAgent(model, policies, MODALITIES)
    with pytest.raises(ValueError, match="next_prior='policies'"):
        HybridInterface(plain, levels, LINKED, period=5)
    with pytest.raises(ValueError, match="batch size 1, the levels 2"):
        HybridInterface(agent, small_levels(2), LINKED, period=5)
    with pytest.raises(ValueError, match="inference must be one of"):
        DiscreteAgent(model, policies, MODALITIES, settings=DiscreteSettings(inference="loopy"))


def test_bad_likelihoods_are_named_by_the_model():
    gen = torch.Generator().manual_seed(6)
    B = [simplex(gen, s, s, u) for s, u in zip(STATES, CONTROLS, strict=True)]
    A = simplex(gen, 2, *STATES)
    with pytest.raises(ValueError, match="A\\[0\\] \\(modality 0\\): columns must sum to 1"):
        DiscreteModel([A * 1.5], B)
    with pytest.raises(ValueError, match="A\\[0\\] \\(modality 0\\): expected shape \\(\\[B,\\] O, 2, 2, 2\\) from B"):
        DiscreteModel([simplex(gen, 2, 2, 3, 2)], B)  # a factor of size 3 where B has 2


def test_a_failing_discrete_step_leaves_the_agent_unchanged():
    """(d) a bad discrete observation at a period's end raises naming the modality, and the step is undone."""
    scene = Scene(batch=1)
    agent = replanning_agent(scene)
    for _ in range(PERIOD - 1):
        agent.step(inputs=scene.inputs())
    before = {k: v.clone() for k, v in agent.state_dict().items() if isinstance(v, torch.Tensor)}
    agent.interface.observe = lambda: {"touch": torch.tensor([5])}
    with pytest.raises(ValueError, match="evidence\\[2\\]: outcome indices must lie in \\[0, 2\\)"):
        agent.step(inputs=scene.inputs())
    for key, value in agent.state_dict().items():
        if isinstance(value, torch.Tensor):
            assert torch.equal(value, before[key]), key
    agent.interface.observe = lambda: {"reach_cause": torch.tensor([0])}
    with pytest.raises(ValueError, match="observe\\(\\) gave \\['reach_cause'\\]"):
        agent.step(inputs=scene.inputs())
    agent.interface.observe = lambda: {"touch": scene.touch()}
    agent.step(inputs=scene.inputs())  # the retried step runs
    assert int(agent.interface.agent.t) == 2


def test_an_interface_needs_its_levels():
    scene = Scene(batch=1)
    agent = replanning_agent(scene)
    with pytest.raises(ValueError, match="an interface needs the levels"):
        HybridAgent(list(agent.units.values()), interface=agent.interface, dt=0.1)
