"""Hybrid levels of an IE hierarchy: the reduced log-evidences of all levels in one batched call (eq:log_ev).

Oracles (float64):

* conjugate Gaussian evidence, computed level by level and entry by entry with ``torch.distributions.Normal``:
  the first-order beliefs are set to the posterior of a pseudo-observation ``y ~ N(x', Λ⁻¹)`` of each level's
  entries (``P = Π + Λ``, ``μ' = (Π η' + Λ y) / P``), so every evidence is a Gaussian in ``y`` and
  ``L_m = ln N(y; f_m, Π_m⁻¹ + Λ⁻¹) − ln N(y; η', Π⁻¹ + Λ⁻¹)``, with ``f_m = W_m x + b_m − x + V_m x'`` and
  ``η' = Σ_m v_m f_m`` recomputed here from the intentions' matrices. ``V_m`` feeds the targets' velocity forward
  (``V_ij = W_ij / (1 − W_ii)`` off the diagonal, written out here): the entries a target row reads are kept rows
  (``V = 0`` there), whose posterior ``x'`` is computed first, so the oracle is the exact conjugate evidence of the
  other rows given the targets' believed motion, as it is given the believed ``x``;
* a Python loop over the levels calling :func:`reduced_log_evidence` on each level's own, unpadded tensors;
* :class:`HybridUnit`, the single-unit hybrid unit, for a level that covers a whole unit.

The batched call and the oracles differ only by rounding (``EXACT``, 1e-10, float64).
"""

from __future__ import annotations

import copy
import dataclasses
import io
import math

import pytest
import torch
from torch.distributions import Normal

from pcaif import Attractor, Intentions, Precision, Unit
from pcaif.core import copy_intentions
from pcaif.hierarchy import PlanarIE, SumDynamics, ie_units
from pcaif.hybrid import (
    HybridAgent,
    HybridLevel,
    HybridLevels,
    HybridUnit,
    level_entries,
    posture_intentions,
    reduced_log_evidence,
    velocity_weights,
    with_stay,
)
from pcaif.kinematics.tree import chain
from tests.common import EXACT, STEADY, assert_close

pytestmark = pytest.mark.usefixtures("float64_default")

NAN = float("nan")
ENTITIES, LINKS = 2, 3  #: self and a ball (its potential configuration), a 3-link chain
SHAPES = {"intrinsic": (ENTITIES, LINKS), "extrinsic": (ENTITIES, LINKS, 4)}
F64 = torch.float64  #: module constants are built at import, before the float64 fixture
PI_I = torch.tensor([[1.0, 2.0, 0.5], [1.5, 1.0, 1.0]], dtype=F64)  #: Π_x of the intrinsic unit, per entry
PI_E = 0.8  #: Π_x of the extrinsic unit
LAMBDA = {
    "grip": torch.tensor([0.7, 1.3], dtype=F64),
    "reach": 1.1,
    "elbow": torch.tensor([0.9, 0.6], dtype=F64),
}  #: pseudo-data precisions


def level_specs(feed_forward: bool = True) -> list[HybridLevel]:
    """Three levels in two units, with different M (3, 2, 2) and n (2, 4, 2) and windows:

    * ``grip``: the self's last two joint angles (intrinsic), intentions open / closed / stay;
    * ``reach``: the hand position of both entities (extrinsic), intentions stay / self's hand ← the ball's;
    * ``elbow``: the self's elbow position (extrinsic), a point target / stay, with reduced precisions.
    """
    grip = posture_intentions(torch.tensor([[0.5, -0.5], [1.0, 1.0], [NAN, NAN]]))
    reach = with_stay(copy_intentions(ENTITIES, 2, [1]), first=True)
    elbow = posture_intentions(torch.tensor([[0.3, 0.9], [NAN, NAN]]))
    pi_grip = PI_I[0, 1:]
    return [
        HybridLevel("grip", "intrinsic", grip, window=2, posterior_precision=pi_grip + LAMBDA["grip"], entries=(0, slice(1, 3))),
        HybridLevel(
            "reach",
            "extrinsic",
            reach,
            window=3,
            posterior_precision=PI_E + LAMBDA["reach"],
            entries=(slice(None), 2, slice(0, 2)),
            feed_forward=feed_forward,
        ),
        HybridLevel(
            "elbow",
            "extrinsic",
            elbow,
            window=4,
            posterior_precision=PI_E + LAMBDA["elbow"],
            entries=(0, 1, slice(0, 2)),
            reduced_precisions=torch.tensor([[0.5], [1.4]]),
            prior=torch.tensor([0.3, 0.7]),
        ),
    ]


def ie_hierarchy(batch: int, extra_dynamics=None):
    """The levels and the IE units of the chain (self and ball), the levels' dynamics in both units (with other
    dynamics, a ``SumDynamics``, the reach level without feed-forward: a sum passes the 0th order alone)."""
    levels = HybridLevels(level_specs(feed_forward=extra_dynamics is None), SHAPES, batch_size=batch)
    ie = PlanarIE(chain([1.0, 0.8, 0.5]))
    dyn_e = (
        levels.dynamics("extrinsic") if extra_dynamics is None else SumDynamics([levels.dynamics("extrinsic"), extra_dynamics])
    )
    units = ie_units(
        ie,
        torch.tensor([[0.3, 0.2, 0.1], [0.9, 0.4, 0.3]]),
        Precision(1.0),
        intrinsic={"dynamics": levels.dynamics("intrinsic"), "dynamics_precision": Precision(PI_I)},
        extrinsic={"dynamics": dyn_e, "dynamics_precision": Precision(PI_E)},
        batch_size=batch,
    )
    return levels, {u.name: u for u in units}


def level_problem(levels: HybridLevels, units: dict, seed: int, other=None):
    """Random 0th orders and ``v``; first orders set to the conjugate posterior of pseudo-data ``y`` at each level.

    Returns the beliefs, ``v`` and, per level, ``(x, y, η', f (B, M, n), Π, Λ, Π_m, f without V_m x')`` for the oracles.
    ``other(x_unit)`` is extra dynamics of the extrinsic unit, added to ``η'`` and every ``f_m``; there is no
    feed-forward then (as in :func:`ie_hierarchy`).
    """
    g = torch.Generator().manual_seed(seed)
    batch = levels.batch_size
    beliefs = {}
    for name, u in units.items():
        mu = torch.zeros(batch, 2, *u.state_shape)
        mu[:, 0] = torch.randn(batch, *u.state_shape, generator=g)
        beliefs[name] = (mu, None)
    probs = torch.zeros(batch, levels.count, max(levels.counts))
    per_level = {}
    for i, spec in enumerate(level_specs(feed_forward=other is None)):
        m = spec.intentions.count
        probs[:, i, :m] = torch.softmax(torch.randn(batch, m, generator=g), -1)
        entries = level_entries(SHAPES[spec.unit], spec.entries)
        n = len(entries)
        x = beliefs[spec.unit][0][:, 0].reshape(batch, -1)[:, entries]  # (B, n)
        w, b = spec.intentions.weights, spec.intentions.biases
        f0 = torch.einsum("mij,bj->bmi", w, x) + b - x.unsqueeze(1)  # (B, M, n): W_m x + b_m − x
        if other is not None and spec.unit == "extrinsic":
            f0 = f0 + other(beliefs["extrinsic"][0][:, 0], None).reshape(batch, -1)[:, entries].unsqueeze(1)
        rate = 1 - w.diagonal(dim1=-2, dim2=-1)  # (M, n): k_i = 1 − W_ii
        off = w - torch.diag_embed(w.diagonal(dim1=-2, dim2=-1))
        v = off / torch.where(rate == 0, 1.0, rate).unsqueeze(-1) if spec.feed_forward else torch.zeros_like(w)
        read = (v != 0).any(0).any(0)  # (n,) the entries whose x' a target row reads
        assert not (v[:, read] != 0).any()  # they are kept rows: their x' comes first
        pi = (PI_I.reshape(-1)[entries] if spec.unit == "intrinsic" else torch.full((n,), PI_E)).expand(n)
        lam = torch.as_tensor(LAMBDA[spec.name]).expand(n)
        pi_m = pi.expand(m, n) if spec.reduced_precisions is None else torch.as_tensor(spec.reduced_precisions).expand(m, n)
        y = torch.randn(batch, n, generator=g)
        mu1 = (pi * (probs[:, i, :m].unsqueeze(-1) * f0).sum(1) + lam * y) / (pi + lam)  # exact on the kept rows
        f = f0 + torch.einsum("mij,bj->bmi", v, mu1)  # f_m = W_m x + b_m − x + V_m x' (V reads kept rows only)
        eta = (probs[:, i, :m].unsqueeze(-1) * f).sum(1)  # (B, n): η' (including the other dynamics)
        mu1 = (pi * eta + lam * y) / (pi + lam)  # the conjugate posterior mean of x' (unchanged on the kept rows)
        beliefs[spec.unit][0][:, 1].view(batch, -1)[:, entries] = mu1  # a view: written into the beliefs
        per_level[spec.name] = (x, y, eta, f, pi, lam, pi_m, f0)
    return beliefs, probs, per_level


def conjugate_evidence(y, eta, f, pi, lam, pi_m) -> torch.Tensor:
    """``ln N(y; f_m, Π_m⁻¹ + Λ⁻¹) − ln N(y; η', Π⁻¹ + Λ⁻¹)`` summed over the entries: ``(B, M)``."""
    full = Normal(eta, (1 / pi + 1 / lam).sqrt()).log_prob(y).sum(-1, keepdim=True)
    reduced = Normal(f, (1 / pi_m + 1 / lam).sqrt()).log_prob(y.unsqueeze(1)).sum(-1)
    return reduced - full


@pytest.mark.parametrize("with_other_dynamics", [False, True])
def test_batched_evidence_equals_a_loop_and_each_levels_closed_form(with_other_dynamics):
    """(a) one call over the level axis = a per-level loop = each level's conjugate evidence, float64."""
    other = Attractor(target=0.25, gain=0.7) if with_other_dynamics else None  # acts on every extrinsic entry
    levels, units = ie_hierarchy(batch=3, extra_dynamics=other)
    levels.check_units(units)
    beliefs, probs, per_level = level_problem(levels, units, seed=0, other=other)
    batched = levels.log_evidence(units, beliefs, probs)  # (B, Lv, M)
    assert batched.shape == (3, 3, 3)
    for i, name in enumerate(levels.names):
        m = levels.counts[i]
        x, y, eta, f, pi, lam, pi_m, _ = per_level[name]
        closed = conjugate_evidence(y, eta, f, pi, lam, pi_m)
        looped = reduced_log_evidence((pi * eta + lam * y) / (pi + lam), pi + lam, eta, pi, f, pi_m)
        assert_close(batched[:, i, :m], closed, EXACT, msg=f"level {name} vs its closed form")
        assert_close(batched[:, i, :m], looped, EXACT, msg=f"level {name} vs the loop")
        assert (batched[:, i, m:] == 0).all()  # padding
    assert closed.abs().max() > 0.1  # the oracle is not trivially zero
    if other is None:  # the feed-forward changes the reach level's evidence: the oracle would see it missing
        x, y, eta, f, pi, lam, pi_m, f0 = per_level["reach"]
        assert (conjugate_evidence(y, eta, f0, pi, lam, pi_m) - batched[:, 1, :2]).abs().max() > 0.1


def test_the_units_dynamics_are_each_levels_full_prior():
    """``levels.dynamics(unit)(x)`` = ``Σ_m v_m f_m`` on each level's entries and 0 on the others (eq:traj_prior)."""
    levels, units = ie_hierarchy(batch=2)
    beliefs, probs, per_level = level_problem(levels, units, seed=1)
    levels.probs = probs
    for unit in ("intrinsic", "extrinsic"):
        dynamics = units[unit].dynamics
        x = beliefs[unit][0][:, 0] if dynamics.window == 1 else beliefs[unit][0][:, :2]  # the reach level reads x'
        got = dynamics(x, None).reshape(2, -1)
        want = torch.zeros_like(got)
        for spec in level_specs():
            if spec.unit == unit:
                want[:, level_entries(SHAPES[unit], spec.entries)] = per_level[spec.name][2]
        assert_close(got, want, EXACT, msg=unit)


def test_a_level_over_a_whole_unit_is_the_hybrid_unit():
    """A level whose entries are all of a unit gives HybridUnit's evidence (the single-unit implementation)."""
    intentions = with_stay(Intentions(torch.randn(2, 3, 3, generator=torch.Generator().manual_seed(2)), torch.ones(2, 3)))
    g = torch.Generator().manual_seed(3)
    mu_x = torch.randn(4, 2, 3, generator=g)
    probs = torch.softmax(torch.randn(4, 3, generator=g), -1)
    single = Unit("u", (3,), dynamics=intentions, dynamics_precision=Precision(1.3), cause_shape=(3,), batch_size=4)
    want = HybridUnit(single, "c", posterior_precision=2.0).log_evidence(single, mu_x, probs)
    level = HybridLevel("c", "u", intentions, window=1, posterior_precision=2.0, feed_forward=False)  # as HybridUnit
    levels = HybridLevels([level], {"u": (3,)}, batch_size=4)
    unit = Unit("u", (3,), dynamics=levels.dynamics("u"), dynamics_precision=Precision(1.3), batch_size=4)
    assert_close(levels.log_evidence({"u": unit}, {"u": (mu_x, None)}, probs.unsqueeze(1))[:, 0], want, EXACT)


def observations(steps: int, batch: int, seed: int) -> list[dict]:
    """Seeded views of the self's joint angles and velocities."""
    g = torch.Generator().manual_seed(seed)
    return [{"intrinsic": {"p": 0.1 * torch.randn(batch, 2, ENTITIES, LINKS, generator=g)}} for _ in range(steps)]


def ie_agent(batch: int) -> HybridAgent:
    from pcaif import Likelihood

    levels, units = ie_hierarchy(batch)
    proprio = Likelihood(lambda x, v: x, Precision(torch.tensor([1.0, 0.5]).view(2, 1, 1)), linear=True)
    units["intrinsic"].likelihoods["p"] = proprio
    return HybridAgent(list(units.values()), levels=levels, dt=0.1)


def test_agent_accumulates_and_compares_each_level_in_its_own_window():
    """``l ← l + Δt L`` every step; at each level's window end ``v ← σ(ln H + l)`` and ``l ← 0`` (no discrete model)."""
    agent = ie_agent(batch=2)
    levels = agent.levels
    windows = [spec.window for spec in level_specs()]
    expected_l = torch.zeros_like(levels.accumulated)
    log_prior = levels.log_prior.clone()
    for t, obs in enumerate(observations(8, 2, seed=4)):
        probs = levels.probs.clone()
        agent.step(inputs=obs)
        expected_l = expected_l + agent.dt * levels.log_evidence(agent.units, None, probs)  # at the stored new beliefs
        for i, w in enumerate(windows):
            if (t + 1) % w == 0:
                assert_close(levels.probs[:, i], torch.softmax(log_prior[:, i] + expected_l[:, i], -1), EXACT)
                assert_close(levels.last_evidence[:, i], expected_l[:, i], EXACT)
                expected_l[:, i] = 0.0
            else:
                assert_close(levels.probs[:, i], probs[:, i], EXACT)  # held through the window
        assert_close(levels.accumulated, expected_l, EXACT, msg=f"step {t}")


def test_batch_equals_loop_and_checkpoint_resumes_exactly():
    inputs = observations(7, 3, seed=5)
    together = ie_agent(batch=3)
    for obs in inputs:
        together.step(inputs=obs)
    for b in range(3):
        alone = ie_agent(batch=1)
        for obs in inputs:
            alone.step(inputs={"intrinsic": {"p": obs["intrinsic"]["p"][b : b + 1]}})
        assert_close(alone.levels.probs, together.levels.probs[b : b + 1], EXACT)
        assert_close(alone.levels.accumulated, together.levels.accumulated[b : b + 1], EXACT)
    agent = ie_agent(batch=2)
    pairs = [{"intrinsic": {"p": o["intrinsic"]["p"][:2]}} for o in inputs]
    for obs in pairs[:3]:
        agent.step(inputs=obs)
    buffer = io.BytesIO()
    torch.save(agent.state_dict(), buffer)
    buffer.seek(0)
    resumed = ie_agent(batch=2)
    resumed.load_state_dict(torch.load(buffer))
    reference = copy.deepcopy(agent)
    for obs in pairs[3:]:
        resumed.step(inputs=obs)
        reference.step(inputs=obs)
    assert_close(resumed.levels.probs, reference.levels.probs, EXACT)
    assert_close(resumed.units["extrinsic"].mu_x, reference.units["extrinsic"].mu_x, EXACT)


def test_to_moves_the_levels_and_their_dynamics():
    agent = ie_agent(batch=2).to(torch.float32)
    assert agent.levels.probs.dtype == agent.levels.weights.dtype == torch.float32
    obs = observations(3, 2, seed=6)
    for o in obs:
        agent.step(inputs={"intrinsic": {"p": o["intrinsic"]["p"].float()}})
    assert agent.levels.accumulated.dtype == torch.float32 and torch.isfinite(agent.levels.accumulated).all()


def test_posture_intentions_set_some_entries_and_keep_the_rest():
    x = torch.tensor([[0.2, -0.4, 1.0]])
    f = posture_intentions(torch.tensor([[1.0, NAN, 0.0], [NAN, NAN, NAN]])).attractors(x)
    assert_close(f[0], torch.tensor([[0.8, 0.0, -1.0], [0.0, 0.0, 0.0]]), EXACT)
    f = posture_intentions(torch.tensor([[1.0, NAN, 0.0]]), gain=0.5).attractors(x)  # f = k (ρ − x) on the set entries
    assert_close(f[0], torch.tensor([[0.4, 0.0, -0.5]]), EXACT)


# ---------------------------------------------------------------------- bad input (d)
def spec(**kw) -> HybridLevel:
    base = dict(
        name="a",
        unit="u",
        intentions=posture_intentions(torch.tensor([[1.0, 2.0], [NAN, NAN]])),
        window=2,
        posterior_precision=1.0,
        entries=(slice(0, 2),),
    )
    base.update(kw)
    return HybridLevel(**base)


@pytest.mark.parametrize(
    "levels, shapes, match",
    [
        ([spec()], {}, "units \\['u'\\] have no state shape"),
        ([spec(entries=(slice(2, 9),))], {"u": (3,)}, "hybrid level 'a': intentions act on 2 entries, its entries are 1"),
        ([spec(entries=torch.tensor([0, 5]))], {"u": (3,)}, "hybrid level 'a': entries .* out of range"),
        ([spec(), spec(name="b", entries=(slice(1, 3),))], {"u": (3,)}, "hybrid levels 'a' and 'b' share entry 1 of unit 'u'"),
        ([spec(), spec()], {"u": (3,)}, "level names must be unique"),
        ([spec(prior=torch.tensor([0.5, 0.6]))], {"u": (3,)}, "hybrid level 'a': prior must sum to 1"),
        ([spec(prior=torch.tensor([1.0]))], {"u": (3,)}, "hybrid level 'a': prior must have shape \\(2,\\)"),
        ([spec(window=0)], {"u": (3,)}, "hybrid level 'a': window must be an integer >= 1"),
        ([spec(posterior_precision=-1.0)], {"u": (3,)}, "hybrid level 'a': posterior_precision must be finite and > 0"),
        ([spec(reduced_precisions=torch.ones(3, 2))], {"u": (3,)}, "hybrid level 'a': reduced_precisions of shape \\(3, 2\\)"),
    ],
)
def test_bad_levels_are_named(levels, shapes, match):
    with pytest.raises(ValueError, match=match):
        HybridLevels(levels, shapes)


def test_units_that_do_not_fit_the_levels_are_refused():
    levels = HybridLevels([spec()], {"u": (3,)})
    plain = Unit("u", (3,), dynamics=Attractor(0.0), dynamics_precision=Precision(1.0))
    with pytest.raises(ValueError, match="the dynamics of unit 'u' do not include levels.dynamics\\('u'\\)"):
        HybridAgent([plain], levels=levels, dt=0.1)
    other_shape = Unit("u", (4,), dynamics=levels.dynamics("u"), dynamics_precision=Precision(1.0))
    with pytest.raises(ValueError, match="unit 'u' has state shape \\(4,\\), the levels were built for \\(3,\\)"):
        HybridAgent([other_shape], levels=levels, dt=0.1)
    with pytest.raises(ValueError, match="unit 'u' is not one of the agent's units"):
        HybridAgent([Unit("w", (3,))], levels=levels, dt=0.1)
    small_posterior = HybridLevels([spec(posterior_precision=0.5, reduced_precisions=0.1)], {"u": (3,)})
    unit = Unit("u", (3,), dynamics=small_posterior.dynamics("u"), dynamics_precision=Precision(1.0))
    with pytest.raises(ValueError, match="reduced posterior precision"):
        HybridAgent([unit], levels=small_posterior, dt=0.1)
    follow = Intentions(torch.tensor([[[0.5, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]]), torch.zeros(1, 3))
    moving = HybridLevels([spec(intentions=follow, entries=None)], {"u": (3,)})  # reads the target's x'
    summed = Unit("u", (3,), dynamics=SumDynamics([moving.dynamics("u"), Attractor(0.0)]), dynamics_precision=Precision(1.0))
    with pytest.raises(ValueError, match="unit 'u' has levels that feed their targets' velocity forward"):
        HybridAgent([summed], levels=moving, dt=0.1)


def test_a_bad_prior_changes_nothing():
    levels = HybridLevels([spec()], {"u": (3,)}, batch_size=2)
    before = levels.log_prior.clone()
    for bad, match in [
        (torch.tensor([0.2, 0.2]), "must sum to 1"),
        (torch.ones(3, 2) / 2, "must have shape"),
        (torch.tensor([1.5, -0.5]), ">= 0"),
    ]:
        with pytest.raises(ValueError, match=match):
            levels.set_prior("a", bad)
        assert torch.equal(levels.log_prior, before)
    with pytest.raises(ValueError, match="unknown level 'z'"):
        levels.set_prior("z", torch.tensor([0.5, 0.5]))
    levels.set_prior("a", torch.tensor([[0.25, 0.75], [1.0, 0.0]]))
    assert_close(levels.log_prior[1, 0], torch.tensor([0.0, -math.inf]), EXACT)


def test_a_capped_level_is_the_conjugate_evidence_of_its_capped_priors():
    """``max_speed`` caps each ``f_m = W_m x + b_m − x`` at ``‖f_m‖ ≤ s`` over the level's entries, in the unit's
    dynamics and in the evidence alike; an uncapped level of the same unit is unchanged, bit for bit."""
    far = posture_intentions(torch.tensor([[3.0, -4.0], [0.3, 0.4], [NAN, NAN]]), gain=1.0)  # ‖f_0‖ ≈ 5 at x ≈ 0
    specs = [
        HybridLevel("capped", "u", far, window=1, posterior_precision=2.2, entries=slice(0, 2), max_speed=1.0),
        HybridLevel("free", "u", copy.deepcopy(far), window=1, posterior_precision=2.2, entries=slice(2, 4)),
    ]
    levels = HybridLevels(specs, {"u": (4,)}, batch_size=3)
    unit = Unit("u", (4,), dynamics=levels.dynamics("u"), dynamics_precision=Precision(1.5), batch_size=3)
    g = torch.Generator().manual_seed(7)
    x = 0.2 * torch.randn(3, 4, generator=g)
    probs = torch.softmax(torch.randn(3, 2, 3, generator=g), -1)
    levels.probs = probs
    f = torch.stack([far.attractors(x[:, k : k + 2]) for k in (0, 2)], 1)  # (B, Lv, M, 2): each level's own entries, uncapped
    capped = f[:, 0] / (f[:, 0].norm(dim=-1, keepdim=True) / 1.0).clamp_min(1.0)
    assert (f[:, 0, 0].norm(dim=-1) > 4).all() and (f[:, 0, 1].norm(dim=-1) < 1).all()  # one capped, one not
    assert_close(capped[:, 0].norm(dim=-1), torch.ones(3), EXACT)
    priors = torch.stack([capped, f[:, 1]], 1)
    eta = (probs.unsqueeze(-1) * priors).sum(2)  # (B, Lv, 2)
    assert_close(unit.dynamics(x, None).view(3, 2, 2), eta, EXACT)
    hessian = torch.autograd.functional.hessian(lambda z: unit.dynamics(z, None).square().sum(), x)
    assert torch.isfinite(hessian).all()  # also where a prior is 0 (stay): an implicit integrator takes it
    lam, y = 0.7, torch.randn(3, 2, 2, generator=g)  # pseudo-data of precision Λ: P = Πₓ + Λ = 2.2
    mu = torch.zeros(3, 2, 4)
    mu[:, 0], mu[:, 1] = x, ((1.5 * eta + lam * y) / (1.5 + lam)).reshape(3, 4)
    evidence = levels.log_evidence({"u": unit}, {"u": (mu, None)}, probs)
    for i in range(2):
        want = conjugate_evidence(y[:, i], eta[:, i], priors[:, i], torch.tensor(1.5), torch.tensor(lam), torch.tensor(1.5))
        assert_close(evidence[:, i], want, EXACT, msg=levels.names[i])
    with pytest.raises(ValueError, match="hybrid level 'a': max_speed must be finite and > 0"):
        HybridLevels([spec(max_speed=0.0)], {"u": (3,)})


def test_targets_are_read_as_given_by_the_other_entries_priors():
    """``targets``: the self's prior ``k (x_ball − x_self)`` sends no gradient to ``x_ball``; the values and the
    gradients to every other entry are those of the same level without targets, and the ball's own prior still
    reaches its belief."""
    weights = torch.eye(2).expand(2, 2, 2).clone()
    weights[1, 0] = torch.tensor([0.4, 0.6])  # i(x)_self = x_self + 0.6 (x_ball − x_self)
    weights[1, 1] = torch.tensor([0.0, 0.9])  # the ball's own prior: f_ball = −0.1 x_ball
    follow = Intentions(weights, torch.zeros(2, 2))
    plain = HybridLevel("a", "u", follow, window=1, posterior_precision=2.0, feed_forward=False)  # x alone
    levels = {t: HybridLevels([dataclasses.replace(plain, targets=t)], {"u": (2,)}, batch_size=3) for t in ((), (1,))}
    probs = torch.softmax(torch.randn(3, 1, 2, generator=torch.Generator().manual_seed(9)), -1)
    x = torch.randn(3, 2, generator=torch.Generator().manual_seed(10))
    out, grads = {}, {}
    for t, lv in levels.items():
        lv.probs = probs
        z = x.clone().requires_grad_(True)
        out[t] = lv.dynamics("u")(z, None)
        grads[t] = [torch.autograd.grad(out[t][:, r].sum(), z, retain_graph=True)[0] for r in range(2)]
    assert torch.equal(out[()], out[(1,)])
    assert_close(grads[(1,)][0][:, 0], grads[()][0][:, 0], EXACT)  # d f_self / d x_self unchanged
    assert (grads[(1,)][0][:, 1] == 0).all() and (grads[()][0][:, 1] != 0).all()  # no gradient to the target
    assert_close(grads[(1,)][1], grads[()][1], EXACT)  # the target's own prior is untouched
    with pytest.raises(ValueError, match="hybrid level 'a': targets must be distinct positions in its 2 entries"):
        HybridLevels([dataclasses.replace(plain, targets=(2,))], {"u": (2,)})


# ---------------------------------------------------------------------- velocity feed-forward
def test_velocity_weights_are_the_motion_of_each_entrys_target():
    """``V_ij = W_ij / (1 − W_ii)`` off the diagonal: a copy at gain k moves with its target's whole velocity, a
    posture and a kept entry with none; a drift row (``W_ii = 1`` reading another entry) has no target and is refused."""
    copy_at = torch.eye(4).expand(2, 4, 4).clone()  # stay; the self's hand toward the ball's at gain 0.3
    copy_at[1, :2] = torch.cat([0.7 * torch.eye(2), 0.3 * torch.eye(2)], 1)
    want = torch.zeros(2, 4, 4)
    want[1, 0, 2] = want[1, 1, 3] = 1.0  # x'_self = x'_ball + 0.3 (x_ball − x_self)
    assert_close(velocity_weights(copy_at), want, EXACT)
    posture = posture_intentions(torch.tensor([[0.5, NAN]]), gain=0.4).weights
    assert (velocity_weights(posture) == 0).all()
    drift = torch.eye(2).unsqueeze(0).clone()
    drift[0, 0, 1] = 0.5
    with pytest.raises(ValueError, match="W_ii = 1 reads other entries"):
        velocity_weights(drift)
    with pytest.raises(ValueError, match="hybrid level 'a': .*no target to move with \\(or give feed_forward=False\\)"):
        HybridLevels([spec(intentions=Intentions(drift, torch.zeros(1, 2)))], {"u": (3,)})


def test_a_moving_target_is_tracked_with_the_closed_form_lag():
    """One entry follows another observed moving at a constant ``u`` (``x'_s = k (x_t − x_s)``, plus ``x'_t`` with the
    feed-forward). The steady lag of a first-order tracker is ``u / k``; fed forward, only the part of ``u`` the target's
    believed motion misses is left, ``(u − μ'_t) / k`` with ``μ'_t = Λ u / (Λ + Π)`` (the seen velocity at ``Λ``
    against the target's own "no motion" prior at ``Π``): ``u Π / (k (Λ + Π))``."""
    from pcaif import Likelihood

    k, u, dt, lam, pi = 0.8, 0.3, 0.1, 5.0, 1.0
    lags = {}
    for feed_forward in (False, True):
        follow = Intentions(torch.tensor([[[1 - k, k], [0.0, 1.0]]]), torch.zeros(1, 2))
        level = HybridLevel("follow", "u", follow, window=5, posterior_precision=pi, feed_forward=feed_forward)
        levels = HybridLevels([level], {"u": (2,)})
        seen = Likelihood(lambda x, v: x[:, 1:2], Precision(lam), linear=True)  # the target's position and velocity
        unit = Unit("u", (2,), dynamics=levels.dynamics("u"), dynamics_precision=Precision(pi), likelihoods={"o": seen})
        agent = HybridAgent([unit], levels=levels, dt=dt)
        for t in range(600):
            agent.step(inputs={"u": {"o": torch.tensor([[[u * dt * (t + 1)], [u]]])}})
        lags[feed_forward] = unit.mu_x[0, 0, 1] - unit.mu_x[0, 0, 0]
        assert_close(unit.mu_x[0, 1, 0], torch.tensor(u), STEADY)  # the follower moves at the target's speed
    assert_close(lags[False], torch.tensor(u / k), STEADY)
    assert_close(lags[True], torch.tensor(u * pi / (k * (lam + pi))), STEADY)
