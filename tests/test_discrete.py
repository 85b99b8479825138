"""The discrete model against its oracles: Bayes' rule, brute-force enumeration of states and policies,
exact smoothing; batches equal loops; seeds reproduce runs; bad matrices give clear errors.

Oracles are plain-Python loops over every state, outcome and policy (``itertools.product``), in float64,
so they share no code with the batched tensor implementation.
"""

from __future__ import annotations

import itertools
import json
import math

import pytest
import torch

from pcaif.cli import main
from pcaif.discrete import (
    CategoricalProcess,
    DiscreteAgent,
    DiscreteModel,
    DiscreteSettings,
    Policies,
    action_marginals,
    evaluate_policies,
    free_energy_terms,
    grid_world,
    infer_states,
    outcome_posterior,
    policy_posterior,
    predict_states,
    select_action,
    smooth,
    tmaze,
)
from pcaif.rollout import Recorder, rollout
from tests.common import assert_close, run_task

#: a mean-field fixed point after many parallel iterations: converged to well below 1e-8 on these mild models
FIXED_POINT = {"rtol": 1e-8, "atol": 1e-8}
F64 = torch.float64


# ---------------------------------------------------------------------- random models
def rand_simplex(gen, *shape, axis=0):
    x = torch.rand(*shape, generator=gen, dtype=F64) + 0.05
    return x / x.sum(axis, keepdim=True)


def random_model(seed, states=(3, 2), controls=(2, 1), outcomes=(3, 2), **kw):
    gen = torch.Generator().manual_seed(seed)
    A = [rand_simplex(gen, o, *states) for o in outcomes]
    B = [rand_simplex(gen, s, s, u) for s, u in zip(states, controls, strict=True)]
    C = [torch.randn(o, generator=gen, dtype=F64) for o in outcomes]
    D = [rand_simplex(gen, s) for s in states]
    return DiscreteModel(A, B, C, D, dtype=F64, **kw), gen


def A_of(model, m, o, s):
    return model.A[m][0][(o, *s)].item()


def joint_states(model):
    return list(itertools.product(*[range(s) for s in model.num_states]))


# ---------------------------------------------------------------------- state inference
def test_one_factor_posterior_is_bayes_rule():
    model, gen = random_model(0, states=(4,), controls=(2,), outcomes=(3, 5))
    prior = [rand_simplex(gen, 2, 4, axis=1)]
    obs = [torch.tensor([0, 2]), torch.tensor([4, 1])]
    q = infer_states(model, obs, prior)[0]
    for b in range(2):
        post = [prior[0][b, s].item() * A_of(model, 0, obs[0][b], (s,)) * A_of(model, 1, obs[1][b], (s,)) for s in range(4)]
        assert_close(q[b], torch.tensor(post, dtype=F64) / sum(post))


def test_factorised_likelihoods_give_exact_marginals():
    """Each modality depends on one factor only: the mean-field posterior is the exact one."""
    gen = torch.Generator().manual_seed(1)
    A0 = rand_simplex(gen, 3, 3).unsqueeze(-1).expand(3, 3, 2).clone()  # depends on factor 0 only
    A1 = rand_simplex(gen, 4, 2).unsqueeze(1).expand(4, 3, 2).clone()  # factor 1 only
    B = [rand_simplex(gen, 3, 3, 1), rand_simplex(gen, 2, 2, 1)]
    model = DiscreteModel([A0, A1], B, dtype=F64)
    prior = [rand_simplex(gen, 1, 3, axis=1), rand_simplex(gen, 1, 2, axis=1)]
    obs = [torch.tensor([2]), torch.tensor([1])]
    qs = infer_states(model, obs, prior)
    exact = torch.zeros(3, 2, dtype=F64)
    for s in joint_states(model):
        exact[s] = prior[0][0, s[0]] * prior[1][0, s[1]] * A_of(model, 0, 2, s) * A_of(model, 1, 1, s)
    exact /= exact.sum()
    assert_close(qs[0][0], exact.sum(1))
    assert_close(qs[1][0], exact.sum(0))


def test_mean_field_is_a_fixed_point_and_bounds_the_surprise():
    model, gen = random_model(2, states=(3, 2, 2), controls=(1, 1, 1), outcomes=(4, 3))
    prior = [rand_simplex(gen, 1, s, axis=1) for s in model.num_states]
    obs = [torch.tensor([3]), torch.tensor([0])]
    qs = infer_states(model, obs, prior, iterations=300)
    ll = {s: math.log(A_of(model, 0, 3, s) * A_of(model, 1, 0, s)) for s in joint_states(model)}
    for f in range(3):  # q_f ∝ prior_f exp(E_{q\f}[ln p(o|s)])
        e = torch.zeros(model.num_states[f], dtype=F64)
        for s, v in ll.items():
            e[s[f]] += v * math.prod(qs[g][0, s[g]].item() for g in range(3) if g != f)
        assert_close(qs[f][0], torch.softmax(e + prior[f][0].log(), 0), FIXED_POINT)
    evidence = sum(math.exp(v) * math.prod(prior[g][0, s[g]].item() for g in range(3)) for s, v in ll.items())
    complexity, inaccuracy = free_energy_terms(model, qs, prior, obs)
    assert (complexity + inaccuracy).item() >= -math.log(evidence) - 1e-12


def test_free_energy_at_the_exact_posterior_is_the_surprise():
    model, gen = random_model(3, states=(5,), controls=(1,), outcomes=(3,))
    prior = [rand_simplex(gen, 1, 5, axis=1)]
    obs = [torch.tensor([1])]
    complexity, inaccuracy = free_energy_terms(model, infer_states(model, obs, prior), prior, obs)
    evidence = sum(prior[0][0, s].item() * A_of(model, 0, 1, (s,)) for s in range(5))
    assert_close(complexity + inaccuracy, torch.tensor([-math.log(evidence)], dtype=F64))


def test_log_evidence_replaces_a_one_hot_and_is_bayes_for_soft_evidence():
    model, gen = random_model(4, states=(3, 2), controls=(1, 1), outcomes=(3, 2))
    prior = [rand_simplex(gen, 2, s, axis=1) for s in model.num_states]
    index = [torch.tensor([2, 0]), None]
    as_log = [torch.nn.functional.one_hot(index[0], 3).to(F64).log(), None]  # 0 at the outcome, −inf elsewhere
    for a, b in zip(infer_states(model, index, prior), infer_states(model, as_log, prior), strict=True):
        assert_close(a, b)
    # soft evidence l on a one-factor model: p(l|s) = Σ_o A[o, s] exp(l_o)
    model1, gen = random_model(5, states=(4,), controls=(1,), outcomes=(3,))
    prior1 = [rand_simplex(gen, 1, 4, axis=1)]
    lev = torch.randn(1, 3, generator=gen, dtype=F64)
    q = infer_states(model1, [lev], prior1)[0][0]
    post = [
        prior1[0][0, s].item() * sum(A_of(model1, 0, o, (s,)) * math.exp(lev[0, o].item()) for o in range(3)) for s in range(4)
    ]
    assert_close(q, torch.tensor(post, dtype=F64) / sum(post))


# ---------------------------------------------------------------------- expected free energy and policies
def brute_force_G(model, qs, actions):
    """Risk + ambiguity of one policy over the full joint state space, by loops (eq:exp)."""
    states = joint_states(model)
    p = {s: math.prod(qs[f][0, s[f]].item() for f in range(len(s))) for s in states}
    G = 0.0
    for step in actions:
        p = {
            s2: sum(p[s1] * math.prod(model.B[f][0][s2[f], s1[f], step[f]].item() for f in range(len(s1))) for s1 in states)
            for s2 in states
        }
        for m, n_out in enumerate(model.num_obs):
            pref = torch.softmax(model.C[m][0], 0)
            for o in range(n_out):
                qo = sum(A_of(model, m, o, s) * p[s] for s in states)
                G += qo * (math.log(qo) - math.log(pref[o].item()))
            G += sum(p[s] * -sum(A_of(model, m, o, s) * math.log(A_of(model, m, o, s)) for o in range(n_out)) for s in states)
    return G


@pytest.mark.parametrize("horizon", [1, 2])
def test_expected_free_energy_by_enumeration(horizon):
    model, gen = random_model(6, states=(3, 2), controls=(2, 2), outcomes=(3, 2))
    policies = Policies.enumerate(model.num_controls, horizon)
    qs = [rand_simplex(gen, 1, s, axis=1) for s in model.num_states]
    G = evaluate_policies(model, qs, policies).G[0]
    expected = [brute_force_G(model, qs, policies.actions[p].tolist()) for p in range(policies.num_policies)]
    assert_close(G, torch.tensor(expected, dtype=F64))


def test_an_explicit_policy_list_with_repeats_and_any_order():
    """The prefix tree of an arbitrary list (shared and unshared prefixes, a duplicate) gives each policy its own G."""
    model, gen = random_model(11, states=(3, 2), controls=(3, 2), outcomes=(2, 3))
    actions = [
        [[2, 1], [0, 0], [1, 1]],
        [[0, 0], [0, 0], [0, 0]],
        [[2, 1], [0, 0], [2, 0]],
        [[0, 1], [2, 1], [0, 0]],
        [[2, 1], [0, 0], [1, 1]],
    ]
    policies = Policies(actions, model.num_controls)
    qs = [rand_simplex(gen, 2, s, axis=1) for s in model.num_states]
    ev = evaluate_policies(model, qs, policies)
    for b in range(2):
        q_b = [q[b : b + 1] for q in qs]
        assert_close(ev.G[b], torch.tensor([brute_force_G(model, q_b, a) for a in actions], dtype=F64))
    for f in range(2):  # the first predicted step of every policy
        for p, a in enumerate(actions):
            assert_close(ev.next_states[f][:, p], qs[f] @ model.B[f][0][:, :, a[0][f]].T)


def test_compiled_step_equals_eager():
    model, gen = random_model(12, states=(3, 2), controls=(2, 2), outcomes=(3, 2))
    seq = [{"m0": torch.randint(0, 3, (2,), generator=gen)} for _ in range(3)]
    eager = run_agent(model, seq, 2)
    agent = DiscreteAgent(model, Policies.enumerate(model.num_controls, 2), ["m0", "m1"], batch_size=2).compile_update()
    for obs, row in zip(seq, eager, strict=True):
        out = agent.step(obs)
        assert_close(agent.G, row[2], {"rtol": 1e-9, "atol": 1e-9})  # fused kernels may reorder float64 sums
        assert torch.equal(out.action, row[3])


def test_policy_posterior_and_action_marginals_by_hand():
    gen = torch.Generator().manual_seed(7)
    G = torch.randn(2, 6, generator=gen, dtype=F64)
    E = rand_simplex(gen, 6)
    policies = Policies.enumerate([3, 2], 1, habits=E)
    q = policy_posterior(G, policies.habits, gamma=2.5)
    for b in range(2):
        w = [math.exp(-2.5 * G[b, p].item()) * E[p].item() for p in range(6)]
        assert_close(q[b], torch.tensor(w, dtype=F64) / sum(w))
    marg = action_marginals(q, policies)
    for f, u_f in enumerate([3, 2]):
        by_hand = [
            [sum(q[b, p].item() for p in range(6) if policies.actions[p, 0, f] == u) for u in range(u_f)] for b in range(2)
        ]
        assert_close(marg[f], torch.tensor(by_hand, dtype=F64))
    assert torch.equal(select_action(marg), torch.stack([m.argmax(-1) for m in marg], -1))


def test_stochastic_selection_samples_the_sharpened_marginal():
    p = torch.tensor([[0.5, 0.3, 0.2]], dtype=F64).expand(20000, 3)
    picks = select_action([p], "stochastic", precision=2.0, generator=torch.Generator().manual_seed(0))[:, 0]
    target = torch.tensor([0.25, 0.09, 0.04]) / 0.38
    freq = torch.bincount(picks, minlength=3).double() / 20000
    assert (freq - target).abs().max() < 5 * math.sqrt(0.25 / 20000)  # five standard errors of a frequency


def test_enumerated_policies_order_and_count():
    pol = Policies.enumerate([2, 3], 2)
    assert pol.actions.shape == (36, 2, 2)
    assert pol.actions[0].tolist() == [[0, 0], [0, 0]] and pol.actions[1].tolist() == [[0, 0], [0, 1]]
    assert pol.actions[-1].tolist() == [[1, 2], [1, 2]]
    assert len({tuple(a.flatten().tolist()) for a in pol.actions}) == 36


# ---------------------------------------------------------------------- learning
def test_smoothing_of_the_first_state_by_enumeration():
    model, gen = random_model(8, states=(3,), controls=(2,), outcomes=(3,))
    obs, actions = [2, 0, 1], [1, 0]
    prior, filtered = [model.D[0]], []
    for t, o in enumerate(obs):
        q = infer_states(model, [torch.tensor([o])], prior)
        filtered.append(q[0])
        if t < len(actions):
            prior = predict_states(model, q, torch.tensor([[actions[t]]]))
    mats = [model.B[0][:, :, :, u] for u in actions]
    gamma = smooth(filtered, mats)
    marg = [torch.zeros(3, dtype=F64) for _ in obs]  # p(s_t, o_{1:3}) summed over every state sequence
    for seq in itertools.product(range(3), repeat=3):
        p = model.D[0][0, seq[0]].item() * A_of(model, 0, obs[0], (seq[0],))
        for t in (1, 2):
            p *= model.B[0][0, seq[t], seq[t - 1], actions[t - 1]].item() * A_of(model, 0, obs[t], (seq[t],))
        for t in range(3):
            marg[t][seq[t]] += p
    for t in range(3):
        assert_close(gamma[t][0], marg[t] / marg[t].sum())


def test_dirichlet_counts_of_A_and_D():
    w = tmaze(dtype=F64)
    pA = [a * 10 for a in w.A]
    pD = [w.D[0], torch.ones(2, dtype=F64)]
    model = DiscreteModel(None, w.B, w.C, pA=pA, pD=pD, dtype=F64)
    agent = DiscreteAgent(
        model, Policies.enumerate([4, 1], 2), w.modalities, settings=DiscreteSettings(learn_A=True, learn_D=True)
    )
    obs = {
        "location": torch.tensor([0]),
        "reward": torch.tensor([0]),
        "cue": torch.tensor([1]),
        "new_trial": torch.tensor([True]),
    }
    prior = [d.clone() for d in agent.model.D]
    agent.step(obs)
    qs = agent.qs
    j = (qs[0][0, :, None] * qs[1][0, None, :]).unsqueeze(0)  # (1, 4, 2)
    for m, key in enumerate(w.modalities):
        onehot = torch.nn.functional.one_hot(obs[key], w.A[m].shape[0]).to(F64)
        assert_close(agent.model.pA[m], pA[m] + onehot[:, :, None, None] * j[:, None])
    assert_close(agent.model.A[0], agent.model.pA[0] / agent.model.pA[0].sum(1, keepdim=True))
    # a one-step trial ends: pD grows by the smoothed (here: the only) posterior of its first state
    agent.step(obs)
    assert_close(agent.model.pD[1], pD[1] + qs[1])
    assert_close(agent.model.D[1], agent.model.pD[1] / agent.model.pD[1].sum())
    assert prior[1].shape == agent.model.D[1].shape


# ---------------------------------------------------------------------- the agent
def run_agent(model, obs_seq, batch, seed=0, **settings):
    agent = DiscreteAgent(model, Policies.enumerate(model.num_controls, 2), ["m0", "m1"], batch_size=batch, seed=seed,
                          settings=DiscreteSettings(**settings))  # fmt: skip
    rows = []
    for obs in obs_seq:
        out = agent.step(obs)
        rows.append((torch.cat(agent.qs, -1), agent.q_pi, agent.G, out.action, out.free_energy))
    return rows


def test_batch_equals_loop():
    model, gen = random_model(9, states=(3, 2), controls=(2, 2), outcomes=(3, 2))
    seq = [{"m0": torch.randint(0, 3, (4,), generator=gen), "m1": torch.randn(4, 2, generator=gen, dtype=F64)} for _ in range(4)]
    batched = run_agent(model, seq, 4)
    for b in range(4):
        single = run_agent(model, [{k: v[b : b + 1] for k, v in obs.items()} for obs in seq], 1)
        for rb, rs in zip(batched, single, strict=True):
            for x, y in zip(rb, rs, strict=True):
                assert_close(x[b : b + 1], y)


def tmaze_pair(batch, seed, selection="stochastic"):
    w = tmaze()
    agent = DiscreteAgent(DiscreteModel(w.A, w.B, w.C, w.D), Policies.enumerate([4, 1], 2), w.modalities, batch_size=batch, seed=seed,
                          settings=DiscreteSettings(action_selection=selection, action_precision=2.0))  # fmt: skip
    plant = CategoricalProcess(DiscreteModel(w.A, w.B, None, w.D), w.modalities, w.factors, batch_size=batch, trial_length=3)
    return agent, plant


def recorded(agent, plant, steps, seed, reset=True):
    rec = Recorder()
    rollout(agent, plant, steps, seed=seed, callbacks=[rec], reset=reset)
    return rec.data


def test_same_seed_same_run_and_checkpoint_resume():
    a = recorded(*tmaze_pair(5, seed=3), 12, seed=11)
    b = recorded(*tmaze_pair(5, seed=3), 12, seed=11)
    assert all(torch.equal(a[k], b[k]) for k in a)
    c = recorded(*tmaze_pair(5, seed=4), 12, seed=11)
    assert not torch.equal(a["action"], c["action"])
    agent, plant = tmaze_pair(5, seed=3)
    first = recorded(agent, plant, 7, seed=11)
    agent2, plant2 = tmaze_pair(5, seed=99)
    agent2.load_state_dict(agent.state_dict())
    plant2.load_state_dict(plant.state_dict())
    rest = recorded(agent2, plant2, 5, seed=None, reset=False)
    assert torch.equal(torch.cat([first["action"], rest["action"]]), a["action"])
    assert torch.equal(torch.cat([first["mu_x/states"], rest["mu_x/states"]]), a["mu_x/states"])


def test_tmaze_agent_visits_the_cue_then_the_rewarded_arm():
    data = recorded(*tmaze_pair(16, seed=0, selection="deterministic"), 15, seed=0)
    loc, ctx = data["info/location"].reshape(5, 3, 16), data["info/context"].reshape(5, 3, 16)
    assert (loc[:, 0] == 3).all() and (loc[:, 1] == 1 + ctx[:, 1]).all()


def test_tmaze_task_counts_only_complete_trials():
    """A run shorter than a trial (3 observations) has no trial; 7 observations hold two and a partial one."""
    for steps, trials in [(1, 0), (2, 0), (7, 2)]:
        job, data = run_task("tmaze", steps=steps)
        assert job.metrics(data)["trials"] == trials, steps


def test_grid_world_agent_reaches_the_goal():
    w = grid_world(5, 5, goal=(4, 3))
    model = DiscreteModel(w.A, w.B, w.C, w.D)
    agent = DiscreteAgent(model, Policies.enumerate(model.num_controls, 2), w.modalities, batch_size=2)
    plant = CategoricalProcess(DiscreteModel(w.A, w.B, None, w.D), w.modalities, w.factors, batch_size=2)
    data = recorded(agent, plant, 9, seed=0)
    assert (data["info/cell"][-1] == 4 * 5 + 3).all()


def test_hybrid_hooks_predict_outcomes_of_the_next_state():
    model, gen = random_model(10, states=(3, 2), controls=(2, 1), outcomes=(3, 2))
    agent = DiscreteAgent(model, Policies.enumerate(model.num_controls, 1), ["m0", "m1"])
    agent.step({"m0": torch.tensor([1])})
    s_next = [
        sum(agent.q_pi[0, p] * model.B[f][0][:, :, agent.policies.actions[p, 0, f]] @ agent.qs[f][0] for p in range(2))
        for f in range(2)
    ]
    for m in range(2):
        v = [
            sum(A_of(model, m, o, s) * s_next[0][s[0]] * s_next[1][s[1]] for s in joint_states(model))
            for o in range(model.num_obs[m])
        ]
        assert_close(agent.predicted_outcomes()[m][0], torch.tensor(v, dtype=F64))
    lev = torch.randn(1, 3, generator=gen, dtype=F64)
    pred = agent.predicted_outcomes()[0]
    assert_close(outcome_posterior(pred, lev), torch.softmax(pred.log() + lev, -1))


def test_dtype_and_device_moves_keep_the_caches():
    w = tmaze(dtype=torch.float32)
    agent = DiscreteAgent(DiscreteModel(w.A, w.B, w.C, w.D, dtype=torch.float32), Policies.enumerate([4, 1], 2), w.modalities)
    agent.to(F64)
    out = agent.step({"location": torch.tensor([0])})
    assert agent.model._A_flat.dtype == F64 and agent.G.dtype == F64 and out.action.tolist() == [[3.0, 0.0]]


def test_docstring_examples_run():
    import doctest

    import pcaif.discrete
    import pcaif.discrete.policies

    for module in (pcaif.discrete, pcaif.discrete.policies):
        assert doctest.testmod(module).failed == 0, module.__name__


def test_cli_runs_tmaze_with_the_run_contract(tmp_path):
    assert main(["run", "tmaze", "--steps", "9", "--out", str(tmp_path), "--no-progress", "--set", "batch_size=2"]) == 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["trials"] == 3 and metrics["cue_then_reward_arm_fraction"] == 1.0
    assert (tmp_path / "tmaze.png").stat().st_size > 0


# ---------------------------------------------------------------------- errors
def bad(match, **overrides):
    gen = torch.Generator().manual_seed(0)
    kw = {
        "A": [rand_simplex(gen, 3, 2, 2), rand_simplex(gen, 2, 2, 2)],
        "B": [rand_simplex(gen, 2, 2, 2), rand_simplex(gen, 2, 2, 1)],
    }
    kw.update(overrides)
    with pytest.raises(ValueError, match=match):
        DiscreteModel(kw.pop("A"), kw.pop("B"), **kw)


def test_bad_matrices_name_the_matrix_index_and_column_sums():
    gen = torch.Generator().manual_seed(1)
    A1 = rand_simplex(gen, 2, 2, 2)
    A1[:, 1, 0] *= 1.5
    bad(r"A\[1\] \(modality 1\): columns must sum to 1.*column \(1, 0\): 1\.5", A=[rand_simplex(gen, 3, 2, 2), A1])
    B0 = rand_simplex(gen, 2, 2, 2)
    B0[0, 0, 1] = -0.1
    bad(r"B\[0\] \(factor 0\): has negative entries", B=[B0, rand_simplex(gen, 2, 2, 1)])
    B1 = torch.full((2, 2, 1), 0.4)
    bad(r"B\[1\] \(factor 1\): columns must sum to 1.*0\.8", B=[rand_simplex(gen, 2, 2, 2), B1])
    bad(r"A\[0\] \(modality 0\): expected shape .*2, 2.* got \(3, 2, 3\)", A=[rand_simplex(gen, 3, 2, 3)])
    bad(r"D\[1\] \(factor 1\): columns must sum to 1", D=[torch.tensor([0.5, 0.5]), torch.tensor([0.7, 0.7])])
    bad(r"C\[0\] \(modality 0\): log-preferences must be finite", C=[torch.tensor([0.0, math.nan, 0.0]), torch.zeros(2)])
    bad(r"C\[1\] \(modality 1\): expected shape", C=[torch.zeros(3), torch.zeros(3)])


def test_bad_policies_and_observations():
    with pytest.raises(ValueError, match=r"actions of factor 1 must lie in \[0, 1\)"):
        Policies([[[0, 1]]], [2, 1])
    with pytest.raises(ValueError, match=r"E \(habits\): must sum to 1"):
        Policies.enumerate([2], 1, habits=torch.tensor([0.5, 0.6]))
    w = tmaze()
    agent = DiscreteAgent(DiscreteModel(w.A, w.B, w.C, w.D), Policies.enumerate([4, 1], 1), w.modalities)
    with pytest.raises(ValueError, match=r"evidence\[1\]: outcome indices must lie in \[0, 3\)"):
        agent.step({"reward": torch.tensor([3])})
    with pytest.raises(ValueError, match=r"evidence\[2\]: log-evidence must be \(1, 2\)"):
        agent.step({"cue": torch.zeros(1, 3)})
    with pytest.raises(ValueError, match="learn_A needs a model built with pA"):
        DiscreteAgent(agent.model, agent.policies, w.modalities, settings=DiscreteSettings(learn_A=True))


# ---------------------------------------------------------------------- checkpoints, devices, setters (review findings)
def tmaze_learner(batch: int, seed: int):
    """A T-maze agent that learns ``A`` (and samples its actions), with its process."""
    w = tmaze(dtype=F64)
    pA = [a * 4 + 0.25 for a in w.A]  # soft counts: the learned A moves every step
    settings = DiscreteSettings(learn_A=True, action_selection="stochastic", action_precision=2.0)
    model = DiscreteModel(None, w.B, w.C, w.D, pA=pA, dtype=F64)
    agent = DiscreteAgent(model, Policies.enumerate([4, 1], 2), w.modalities, batch_size=batch, seed=seed, settings=settings)
    plant = CategoricalProcess(
        DiscreteModel(w.A, w.B, None, w.D, dtype=F64), w.modalities, w.factors, batch_size=batch, trial_length=3
    )
    return agent, plant


def test_checkpoint_resume_with_learned_A_equals_the_uninterrupted_run():
    """Finding 1: the caches derived from A follow a load_state_dict, so a resumed learner plans with the learned A."""
    whole = recorded(*tmaze_learner(4, seed=3), 12, seed=7)
    agent, plant = tmaze_learner(4, seed=3)
    first = recorded(agent, plant, 5, seed=7)
    resumed, plant2 = tmaze_learner(4, seed=99)
    resumed.load_state_dict(agent.state_dict())
    plant2.load_state_dict(plant.state_dict())
    rest = recorded(resumed, plant2, 7, seed=None, reset=False)
    for key in ("action", "mu_x/states", "mu_x/expected_free_energy", "mu_x/policies"):
        assert torch.equal(torch.cat([first[key], rest[key]]), whole[key]), key
    for a, la in zip(resumed.model.A, resumed.model._log_A, strict=True):
        assert torch.equal(la, torch.log(a.clamp_min(torch.finfo(F64).eps)))


def model_snapshot(model: DiscreteModel) -> dict[str, torch.Tensor]:
    """Every buffer and every cache of ``model``, cloned."""
    out = {k: v.clone() for k, v in model.state_dict().items()}
    for name in ("_log_A", "_B_T"):
        out.update({f"{name}{i}": t.clone() for i, t in enumerate(getattr(model, name))})
    out.update({name: getattr(model, name).clone() for name in ("_A_flat", "_ambiguity", "_log_C", "_state_costs")})
    return out


def test_rejected_set_A_and_set_D_leave_the_model_unchanged():
    """Finding 2: candidates are validated before anything is assigned (shapes, sums, modality count, batch sizes)."""
    gen = torch.Generator().manual_seed(13)
    A = [rand_simplex(gen, 3, 3, 2), rand_simplex(gen, 2, 3, 2)]
    B = [rand_simplex(gen, 3, 3, 2), rand_simplex(gen, 2, 2, 1)]
    D = [rand_simplex(gen, 2, 3, axis=1), rand_simplex(gen, 2)]  # D[0] per agent: the model's batch is 2
    model = DiscreteModel(None, B, None, D, pA=[a * 5 for a in A], dtype=F64)
    before = model_snapshot(model)
    bad_sum = [A[0].clone(), A[1].clone()]
    bad_sum[1][:, 2, 1] *= 1.5
    rejected_A = [
        ({"A": bad_sum}, r"A\[1\] \(modality 1\): columns must sum to 1"),
        ({"A": A[:1]}, r"A: expected 2 modalities, got 1"),
        ({"A": [rand_simplex(gen, 3, 3, 3, 2, axis=1), A[1]]}, r"leading batch sizes.*A\[0\]: 3.*D\[0\]: 2"),
        ({"A": A, "pA": [a * 5 for a in A[:1]]}, r"pA: expected 2 modalities, got 1"),
        ({"A": A, "pA": [-a for a in A]}, r"pA\[0\]: .*negative"),
    ]
    for kwargs, message in rejected_A:
        with pytest.raises(ValueError, match=message):
            model.set_A(**kwargs)
        after = model_snapshot(model)
        assert after.keys() == before.keys() and all(torch.equal(after[k], before[k]) for k in before), message
    bad_D = rand_simplex(gen, 2)
    bad_D[0] += 0.5
    rejected_D = [
        ({"D": [D[0], bad_D]}, r"D\[1\] \(factor 1\): columns must sum to 1"),
        ({"D": D[:1]}, r"D: expected 2 factors, got 1"),
        ({"D": [rand_simplex(gen, 3, 3, axis=1), rand_simplex(gen, 2, 2, axis=1)]}, r"leading batch sizes.*D\[0\]: 3, D\[1\]: 2"),
        ({"D": D, "pD": D}, r"pD: the model has no Dirichlet counts over D"),
    ]
    for kwargs, message in rejected_D:
        with pytest.raises(ValueError, match=message):
            model.set_D(**kwargs)
        after = model_snapshot(model)
        assert all(torch.equal(after[k], before[k]) for k in before), message
    # an accepted set_A refreshes the caches: ln A is recomputed from the new A
    new = [rand_simplex(gen, 3, 3, 2), rand_simplex(gen, 2, 3, 2)]
    model.set_A(new)
    assert_close(model._log_A[0][0], new[0].log())
    assert_close(model._A_flat[0], torch.cat([new[0].reshape(3, 6), new[1].reshape(2, 6)]))


def test_batch_size_errors_name_the_tensors_and_sizes():
    """Finding 7: every batch-size error names the offending tensor and both sizes."""
    gen = torch.Generator().manual_seed(14)
    A = [rand_simplex(gen, 2, 2, 3, axis=1)]  # (B, O, S) = (2, 2, 3)
    B = [rand_simplex(gen, 3, 3, 1)]
    with pytest.raises(ValueError, match=r"leading batch sizes must be 1 or one common size, got A\[0\]: 2, D\[0\]: 3"):
        DiscreteModel(A, B, None, [rand_simplex(gen, 3, 3, axis=1)], dtype=F64)
    model = DiscreteModel(A, B, dtype=F64)
    with pytest.raises(ValueError, match=r"batch_size 4: A\[0\] has batch size 2"):
        DiscreteAgent(model, Policies.enumerate([1], 1), ["m0"], batch_size=4)
    with pytest.raises(ValueError, match=r"process: A\[0\] has batch size 2; A, B and D must be shared"):
        CategoricalProcess(model, ["m0"], ["f0"])
    with pytest.raises(ValueError, match=r"process: needs 1 modality and 1 factor names, got \['m0', 'm1'\] and \['f0'\]"):
        CategoricalProcess(DiscreteModel([a[0] for a in A], B, dtype=F64), ["m0", "m1"], ["f0"])


def test_generator_stays_on_the_cpu_and_a_move_keeps_the_sample_stream():
    """Finding 4: the generator does not follow the buffers (a CUDA generator cannot take a CPU state, nor the
    reverse); samples are drawn on it and the action is moved to the model's device. A move (here a
    dtype move, the only one a CPU machine has) keeps the stream: same actions as an agent never moved."""
    whole = recorded(*tmaze_pair(6, seed=5), 9, seed=2)
    agent, plant = tmaze_pair(6, seed=5)
    first = recorded(agent, plant, 4, seed=2)
    agent.to(torch.float32)  # a no-op conversion that still runs _apply
    rest = recorded(agent, plant, 5, seed=None, reset=False)
    assert torch.equal(torch.cat([first["action"], rest["action"]]), whole["action"])
    assert agent.generator.device.type == "cpu" and agent.action.device == agent.model.B_0.device


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_stochastic_agent_on_cuda_draws_the_cpu_run_actions():
    """Finding 4 on a GPU: a stochastic agent moved to CUDA samples without a generator/device mismatch,
    and (the generator being the CPU one) draws the actions of the same agent on the CPU."""
    w = tmaze(dtype=F64)
    gen = torch.Generator().manual_seed(4)
    seq = [{k: torch.randint(0, n, (6,), generator=gen) for k, n in zip(w.modalities, (4, 3, 2), strict=True)} for _ in range(6)]
    agents = [tmaze_pair(6, seed=5)[0].to(F64), tmaze_pair(6, seed=5)[0].to(F64).to("cuda")]
    for obs in seq:
        cpu, cuda = agents[0].step(obs), agents[1].step({k: v.cuda() for k, v in obs.items()})
        assert cuda.action.device.type == "cuda" and torch.equal(cuda.action.cpu(), cpu.action)


def test_evidence_is_validated_once_a_step(monkeypatch):
    """Finding 8: the agent checks the evidence once, before (outside) the possibly compiled step."""
    import pcaif.discrete.agent as agent_module
    import pcaif.discrete.inference as inference_module

    calls = []
    original = inference_module.check_evidence

    def counting(*args):
        calls.append(1)
        return original(*args)

    monkeypatch.setattr(inference_module, "check_evidence", counting)
    monkeypatch.setattr(agent_module, "check_evidence", counting)
    agent, _ = tmaze_pair(2, seed=0, selection="deterministic")
    agent.step({"location": torch.zeros(2, dtype=torch.long)})
    assert len(calls) == 1


def test_one_normalisation_tolerance():
    """Finding 8: the tolerance has one home, used by the model, the policies' habits and the hybrid causes."""
    import inspect

    import pcaif.hybrid.cause
    from pcaif.discrete.model import NORMALISATION_ATOL

    assert pcaif.hybrid.cause.NORMALISATION_ATOL is NORMALISATION_ATOL
    assert inspect.signature(Policies).parameters["atol"].default is NORMALISATION_ATOL
    assert inspect.signature(DiscreteModel).parameters["atol"].default is NORMALISATION_ATOL
