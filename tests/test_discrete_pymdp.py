"""Parity with pymdp (``inferactively-pymdp`` 1.0, JAX) on random models with 2–3 factors, horizons 1–3.

pymdp's conventions, read from its source (``pymdp/control.py``, ``algos.py``, ``maths.py``):

* ``neg_efe = Σ_τ [H[q(o)] − E_{q(s)}[H[A]] + q(o)·C]`` with ``C`` used as given (no log-softmax), so for
  log-normalised preferences ``−neg_efe`` is our ``G = risk + ambiguity``; for raw ``C`` they differ by the
  policy-independent ``T Σ_m logsumexp(C_m)``, and ``q(π)`` is the same;
* the information gain and the utility are sums over modalities, and states are factorised (mean field):
  ``q(o) = A ·(⊗_f q_f)``, the ambiguity is contracted with the product of marginals;
* ``q(π) = softmax(γ neg_efe + ln E)``; the state posterior (``fpi``) is a parallel fixed-point iteration
  from a uniform start, ``num_iter`` times, exact in one pass for one factor; logs clip at float64 ``eps``.

Compared in float64: the policy table, the state posterior, ``G``, ``q(π)``, the action marginals and the
next empirical prior, over two steps.
"""

from __future__ import annotations

import pytest
import torch

pymdp = pytest.importorskip("pymdp")

import jax  # noqa: E402  (pymdp pulls jax in)

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402
from pymdp import control  # noqa: E402
from pymdp.agent import Agent  # noqa: E402

from pcaif.discrete import (  # noqa: E402
    DiscreteModel,
    Policies,
    action_marginals,
    evaluate_policies,
    infer_states,
    policy_posterior,
    predict_states,
)
from tests.common import assert_close  # noqa: E402

#: the same float64 computations in another order (einsum contractions, logsumexp): ~1e-14 apart; far inside
#: the 1e-5 the comparison asks for
PYMDP = {"rtol": 1e-9, "atol": 1e-9}
F64 = torch.float64
GAMMA = 1.7
ITERATIONS = 16

CASES = [  # (states, controls, outcomes, horizon)
    ((3, 2), (2, 2), (3, 2), 1),
    ((3, 2), (2, 1), (4, 2), 2),
    ((2, 3), (2, 2), (2, 3), 3),
    ((2, 2, 3), (2, 1, 2), (3, 2), 1),
    ((3, 2, 2), (2, 2, 1), (2, 4, 2), 2),
    ((2, 2, 2), (2, 1, 1), (3, 2), 3),
]


def rand_simplex(gen, *shape, axis=0):
    x = torch.rand(*shape, generator=gen, dtype=F64) + 0.05
    return x / x.sum(axis, keepdim=True)


def random_case(seed, states, controls, outcomes):
    gen = torch.Generator().manual_seed(seed)
    A = [rand_simplex(gen, o, *states) for o in outcomes]
    B = [rand_simplex(gen, s, s, u) for s, u in zip(states, controls, strict=True)]
    C = [torch.randn(o, generator=gen, dtype=F64) for o in outcomes]
    D = [rand_simplex(gen, s) for s in states]
    return A, B, C, D, gen


def jx(tensors):
    return [jnp.asarray(t.numpy()) for t in tensors]


def th(arrays):
    """pymdp's ``(batch, [time,] S)`` arrays → ours ``(batch, S)``."""
    return [torch.from_numpy(jax.device_get(a).copy()).reshape(a.shape[0], a.shape[-1]) for a in arrays]


#: the first two cases run in the default tier, the rest with ``-m slow`` (each compiles pymdp's jitted step)
FAST_CASES = 2


@pytest.mark.parametrize("case", [pytest.param(i, marks=[pytest.mark.slow] if i >= FAST_CASES else []) for i in range(len(CASES))])
def test_pymdp_parity(case):
    """Even cases give both libraries log-normalised ``C`` (``G = −neg_efe``), odd ones raw ``C`` (an offset)."""
    states, controls, outcomes, horizon = CASES[case]
    A, B, C, D, gen = random_case(100 + case, states, controls, outcomes)
    C = [torch.log_softmax(c, 0) for c in C] if case % 2 == 0 else C
    ours = DiscreteModel(A, B, C, D, dtype=F64)
    policies = Policies.enumerate(controls, horizon)
    E = rand_simplex(gen, policies.num_policies)
    policies = Policies(policies.actions, controls, habits=E)
    theirs = Agent(A=jx(A), B=jx(B), C=jx(C), D=jx(D), E=jnp.asarray(E.numpy()), policy_len=horizon, gamma=GAMMA,
                   num_iter=ITERATIONS, sampling_mode="marginal", action_selection="deterministic")  # fmt: skip
    assert torch.equal(torch.from_numpy(jax.device_get(theirs.policies.policy_arr).copy()), policies.actions)
    offset = horizon * sum(torch.logsumexp(c, 0).item() for c in C)  # 0 for log-normalised C
    prior_ours, prior_theirs = [d.unsqueeze(0) for d in D], theirs.D
    for _ in range(2):
        obs = [torch.randint(0, o, (1,), generator=gen) for o in outcomes]
        qs = infer_states(ours, obs, prior_ours, ITERATIONS)
        qs_theirs = theirs.infer_states([jnp.asarray(o.numpy()) for o in obs], empirical_prior=prior_theirs)
        for a, b in zip(qs, th(qs_theirs), strict=True):
            assert_close(a, b, PYMDP)
        G = evaluate_policies(ours, qs, policies).G
        q_pi = policy_posterior(G, policies.habits, GAMMA)
        q_pi_theirs, neg_efe = theirs.infer_policies(qs_theirs)
        assert_close(G, -torch.from_numpy(jax.device_get(neg_efe).copy()) + offset, PYMDP)
        assert_close(q_pi, torch.from_numpy(jax.device_get(q_pi_theirs).copy()), PYMDP)
        marg_theirs = control.get_marginals(q_pi_theirs[0], theirs.policies.policy_arr, theirs.num_controls)
        for a, b in zip(action_marginals(q_pi, policies), marg_theirs, strict=True):
            assert_close(a[0], torch.from_numpy(jax.device_get(b).copy()), PYMDP)
        action_theirs = theirs.sample_action(q_pi_theirs)
        action = torch.from_numpy(jax.device_get(action_theirs).copy())
        prior_ours = predict_states(ours, qs, action)
        prior_theirs = theirs.update_empirical_prior(action_theirs, qs_theirs)
        for a, b in zip(prior_ours, th(prior_theirs), strict=True):
            assert_close(a, b, PYMDP)
