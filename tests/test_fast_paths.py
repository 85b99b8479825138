"""The eager step's faster paths against the general ones they replace (issue 16), in float64.

Oracles:

* closed-form directional derivatives (:meth:`PlanarIE.jvp`, :func:`rototranslate_jvp`) against ``torch.func.jvp``
  of the same forward function, values and the gradients of a scalar of both outputs (reverse mode through the
  tangent, as the energy's gradient takes it), and against central finite differences;
* the whole update of the tasks' agents (energy, terms, new beliefs, action) with every fast path against the
  same update with each fast path switched back to the general one (``torch.func.jvp`` for every directional
  derivative, each term's energy by :meth:`Precision.energy <pcaif.Precision.energy>` and their sum stacked), at the
  beliefs and observations of a few steps into the task;
* :class:`~pcaif.core.energy.SummedEnergy` (all terms weighted and summed in one product) against the closed form
  ``½ Σ Π ε² − ½ count Σ log Π`` of each term, values and gradients (errors and a learnable precision), also after a
  precision is changed in place or replaced.

Tolerance: ``FAST_PATH`` (float64, 1e-9): the same quantities computed by a different sequence of float64 operations.
"""

from __future__ import annotations

import pytest
import torch

import pcaif.core._jvp as jvp_module
import pcaif.hierarchy.ie as ie_module
from pcaif import rollout
from pcaif.hierarchy import PlanarIE
from pcaif.hierarchy.tools import rototranslate, rototranslate_jvp
from pcaif.progress import showing
from pcaif.runner import build_job, resolve_config
from pcaif.tasks import get_task
from tests.common import FAST_PATH, FINITE_DIFFERENCE, assert_close

pytestmark = pytest.mark.usefixtures("float64_default")


#: the tasks whose bodies the fast paths serve, with overrides that keep a test short
TASKS = {
    "kinematic_tree": {},
    "human_body": {},
    "deep_reach": {},
    "reach_avoid": {"planner.enabled": False},
    "reach": {},
    "affordances": {},
}


def _body(task: str):
    return resolve_config(task, {}).body.spec()


def _general_jvp(fn, primals, tangents):
    return torch.func.jvp(fn, primals, tangents)


@pytest.mark.parametrize("weights", ["lengths", "learnable_lengths", "learnable_weights"])
@pytest.mark.parametrize("task", ["kinematic_tree", "human_body", "deep_reach"])
def test_planar_ie_jvp_equals_forward_mode_ad(task, weights):
    body = _body(task)
    ie = PlanarIE(body, base=(0.3, -0.2, 20.0), **({weights: True} if weights != "lengths" else {}))
    if ie.weights is not None:  # learned weights away from the roto-translation
        ie.weights.data += 0.1 * torch.randn(ie.weights.shape, generator=torch.Generator().manual_seed(1))
    g = torch.Generator().manual_seed(0)
    links = len(body)
    primals = (torch.randn(2, 3, links, generator=g), torch.randn(2, 3, links, 4, generator=g))
    tangents = (torch.randn(2, 3, links, generator=g), torch.randn(2, 3, links, 4, generator=g))
    leaves = [t.clone().requires_grad_() for t in (*primals, *tangents)]
    weights_out = torch.randn(2, 2, 3, links, 4, generator=g)

    def outputs_and_grads(derivative):
        pred, motion = derivative(ie, tuple(leaves[:2]), tuple(leaves[2:]))
        scalar = (weights_out[0] * pred).sum() + (weights_out[1] * motion.square()).sum()
        params = [p for p in ie.parameters()]
        return pred, motion, torch.autograd.grad(scalar, leaves + params)

    general = outputs_and_grads(_general_jvp)
    stacked = lambda fn, p, t: fn.path_jvp(torch.stack([p[0], t[0]]), torch.stack([p[1], t[1]])).unbind(0)  # noqa: E731
    for closed in (outputs_and_grads(lambda fn, p, t: fn.jvp(p, t)), outputs_and_grads(stacked)):
        assert_close(closed[0], general[0], FAST_PATH)
        assert_close(closed[1], general[1], FAST_PATH)
        for a, b in zip(closed[2], general[2], strict=True):
            assert_close(a, b, FAST_PATH)


def test_rototranslate_jvp_equals_finite_differences():
    g = torch.Generator().manual_seed(2)
    angles, lengths, parents = torch.randn(5, generator=g), torch.rand(5, generator=g) + 0.5, torch.randn(5, 4, generator=g)
    d_angles, d_lengths, d_parents = torch.randn(5, generator=g), torch.randn(5, generator=g), torch.randn(5, 4, generator=g)
    frame, motion = rototranslate_jvp(angles, lengths, parents, d_angles, d_lengths, d_parents)
    h = 1e-5
    ahead = rototranslate(angles + h * d_angles, lengths + h * d_lengths, parents + h * d_parents)
    behind = rototranslate(angles - h * d_angles, lengths - h * d_lengths, parents - h * d_parents)
    assert_close(frame, rototranslate(angles, lengths, parents), FAST_PATH)
    assert_close(motion, (ahead - behind) / (2 * h), FINITE_DIFFERENCE)
    # constant lengths: the same as a zero length tangent
    _, constant = rototranslate_jvp(angles, lengths, parents, d_angles, None, d_parents)
    _, zero = rototranslate_jvp(angles, lengths, parents, d_angles, torch.zeros(5), d_parents)
    assert_close(constant, zero, FAST_PATH)


def _task_agent(task: str, overrides: dict, steps: int = 6):
    cfg = resolve_config(task, overrides)
    with showing(False):
        agent, plant = build_job(get_task(task)(cfg))
    rollout(agent, plant, steps, seed=cfg.seed, progress=False)  # beliefs in motion, errors non-zero
    return agent, plant


def _updates(agent, plant, monkeypatch):
    obs = plant.last_observation
    inputs, _ = agent.sensors.read(obs)
    beliefs, action = agent.beliefs(), agent.action
    fast = agent.update(inputs, beliefs, action)
    users = _modules_using_jvp()
    assert users, "no module calls pcaif.core._jvp.jvp: the test would compare a path with itself"
    with monkeypatch.context() as patch:
        for module in users:
            patch.setattr(module, "jvp", _general_jvp)
        patch.setattr(ie_module, "has_closed_form", lambda fn, method="jvp": False)  # IELink's PlanarIE.path_jvp too
        patch.setattr(type(agent), "free_energy", _per_term_free_energy)
        general = agent.update(inputs, beliefs, action)
    return fast, general


def _per_term_free_energy(agent, inputs, beliefs=None):
    """The general path of :meth:`Agent.free_energy <pcaif.Agent.free_energy>`: every unit's terms by
    :meth:`Unit.energy_terms <pcaif.Unit.energy_terms>` (one :meth:`Precision.energy <pcaif.Precision.energy>` a term), stacked and summed."""
    beliefs = agent.beliefs() if beliefs is None else beliefs
    terms = {
        f"{name}/{term}": value
        for name, unit in agent.units.items()
        for term, value in unit.energy_terms(*beliefs[name], inputs.get(name, {}), beliefs).items()
    }
    return torch.stack(list(terms.values())).sum(0), terms


def _modules_using_jvp():
    import pcaif.core.unit as unit
    import pcaif.hierarchy.ie as ie

    return [m for m in (jvp_module, unit, ie) if getattr(m, "jvp", None) is jvp_module.jvp]


@pytest.mark.parametrize("task", list(TASKS))
def test_task_update_equals_the_general_path(task, monkeypatch):
    agent, plant = _task_agent(task, TASKS[task])
    fast, general = _updates(agent, plant, monkeypatch)
    assert_close(fast.free_energy, general.free_energy, FAST_PATH)
    assert fast.terms.keys() == general.terms.keys()
    for key in fast.terms:
        assert_close(fast.terms[key], general.terms[key], FAST_PATH, msg=key)
    for name, (mu_x, mu_v) in fast.beliefs.items():
        assert_close(mu_x, general.beliefs[name][0], FAST_PATH, msg=name)
        if mu_v is not None:
            assert_close(mu_v, general.beliefs[name][1], FAST_PATH, msg=name)
    if fast.action is not None:
        assert_close(fast.action, general.action, FAST_PATH)


@pytest.mark.parametrize("shape", [(), (4,), (3, 1), (2, 3, 4)])
def test_gaussian_energy_equals_its_closed_form(shape):
    from pcaif.core.precision import Precision

    g = torch.Generator().manual_seed(3)
    eps = torch.randn(5, 2, 3, 4, generator=g)
    value = torch.rand(shape, generator=g) + 0.2
    pi = value.expand(eps.shape[1:])  # Π broadcast to one entry per error
    expected = 0.5 * (pi * eps.square()).flatten(1).sum(1) - 0.5 * torch.log(pi).sum()
    assert_close(Precision(value).energy(eps), expected, FAST_PATH)


def test_position_force_puts_the_force_on_the_positions():
    from pcaif.hierarchy.dynamics import position_force

    g = torch.Generator().manual_seed(4)
    x = torch.randn(2, 3, 5, 4, generator=g)
    links = torch.tensor([4, 1, 4])  # a repeated link sums its forces
    force = torch.randn(2, 3, 2, generator=g)
    for entity in range(3):
        expected = torch.zeros_like(x)
        for n, link in enumerate(links.tolist()):
            expected[:, entity, link, :2] += force[:, n]
        assert_close(position_force(x, entity, force, links), expected, FAST_PATH)
    every = torch.randn(2, 5, 2, generator=g)
    expected = torch.zeros_like(x)
    expected[:, 1, :, :2] = every
    assert_close(position_force(x, 1, every), expected, FAST_PATH)


@pytest.mark.parametrize("orders", [1, 2, 3])
def test_euler_step_equals_the_papers_update(orders):
    from pcaif.core.generalized import shift
    from pcaif.core.integrators import _descend

    g = torch.Generator().manual_seed(5)
    mu, grad = torch.randn(3, orders, 2, 4, generator=g), torch.randn(3, orders, 2, 4, generator=g)
    dt, rate = 0.3, 0.7
    expected = mu + dt * (shift(mu) - rate * grad)  # eq:hidden_update, the explicit Euler step
    assert_close(_descend(mu.clone().requires_grad_(), grad, dt, rate), expected, FAST_PATH)
    assert_close(_descend(mu, None, dt), mu + dt * shift(mu), FAST_PATH)
    assert not _descend(mu.clone().requires_grad_(), grad, dt).requires_grad


def test_a_subclass_that_changes_forward_does_not_inherit_the_closed_form():
    """A closed-form jvp is the derivative of its own class's ``forward``: a subclass that scales the output gets
    ``torch.func.jvp`` of its own forward (oracle: the scaled closed form), unless it declares the closed form again."""

    class Scaled(PlanarIE):
        def forward(self, angles, x_e):
            return 2.0 * super().forward(angles, x_e)

    class Declared(PlanarIE):
        jvp = PlanarIE.jvp

    from pcaif.kinematics.tree import BodySpec

    spec = BodySpec([{"name": f"l{j}", "parent": j - 1, "length": length} for j, length in enumerate([1.0, 1.5, 0.7])])
    torch.manual_seed(0)
    angles, d_angles = torch.randn(2, 1, 1, 3).unbind(0)
    x_e, d_x_e = torch.randn(2, 1, 1, 3, 4).unbind(0)
    plain = PlanarIE(spec).double()
    closed = plain.jvp((angles, x_e), (d_angles, d_x_e))
    scaled = Scaled(spec).double()
    value, motion = jvp_module.jvp(scaled, (angles, x_e), (d_angles, d_x_e))
    assert_close(value, 2.0 * closed[0], FAST_PATH)
    assert_close(motion, 2.0 * closed[1], FAST_PATH)
    declared = jvp_module.jvp(Declared(spec).double(), (angles, x_e), (d_angles, d_x_e))
    assert_close(declared[1], closed[1], FAST_PATH)
    # the IE link's stacked form (PlanarIE.path_jvp) is not inherited either
    from pcaif.hierarchy import IELink

    beliefs = {"i": (torch.stack([angles, d_angles], 1), None), "e": (torch.stack([x_e, d_x_e], 1), None)}
    for ie, scale in ((plain, 1.0), (scaled, 2.0)):
        link = IELink(ie, "i", "e", orders=2)(beliefs)  # (B, 2, E, L, 4)
        assert_close(link[:, 0], scale * closed[0], FAST_PATH)
        assert_close(link[:, 1], scale * closed[1], FAST_PATH)


def _closed_form_energy(eps: torch.Tensor, value: torch.Tensor) -> torch.Tensor:
    """``½ Σ Π ε² − ½ Σ log Π`` with ``Π`` broadcast to one entry per error (``eq:pred_error``), per batch element."""
    pi = value.expand(eps.shape[1:])
    return 0.5 * (pi * eps.square()).flatten(1).sum(1) - 0.5 * torch.log(pi).sum()


@pytest.mark.parametrize("learnable", [False, True])
def test_summed_energy_equals_the_closed_form_of_each_term(learnable):
    """Fixed precisions: the weights and constants kept between calls (and rebuilt when a precision changes); one
    learnable precision: built afresh each call, with the precision's gradient."""
    from pcaif.core.energy import SummedEnergy
    from pcaif.core.precision import Precision

    g = torch.Generator().manual_seed(6)
    shapes = [((2, 5), ()), ((2, 3, 4), (2, 1, 1)), ((1, 3, 4, 2), (3, 4, 2)), ((2, 7), (7,))]  # (error, precision)
    eps = [torch.randn(3, *e, generator=g).requires_grad_() for e, _ in shapes]
    values = [torch.rand(p, generator=g) + 0.2 for _, p in shapes]
    precisions = [Precision(v, learnable=learnable and k == 1) for k, v in enumerate(values)]
    summed = SummedEnergy()

    def check():
        total, energies = summed(list(zip(eps, precisions, strict=True)))
        expected = [_closed_form_energy(e, p.value) for e, p in zip(eps, precisions, strict=True)]
        for t, term in enumerate(expected):
            assert_close(energies[:, t], term, FAST_PATH)
        assert_close(total, sum(expected), FAST_PATH)
        wrt = [*eps, precisions[1].log_value] if learnable else eps
        fused = torch.autograd.grad(total.sum(), wrt)
        for a, b in zip(fused, torch.autograd.grad(sum(expected).sum(), wrt), strict=True):
            assert_close(a, b, FAST_PATH)

    check()
    check()  # the kept weights and constants
    with torch.no_grad():
        precisions[2].log_value.add_(0.3)  # changed in place: the kept weights are stale
    check()
    precisions[3].log_value = precisions[3].log_value - 0.2  # a new tensor in its place
    check()
    precisions[0].log_value.data = precisions[0].log_value.data + 0.1  # new storage behind the same tensor
    check()
    with torch.inference_mode():  # a monitoring call: nothing it builds may be kept for the next step's gradient
        summed(list(zip([e.detach() for e in eps], precisions, strict=True)))
    check()


def test_an_overflowing_term_leaves_the_other_terms_finite():
    """A term whose error overflows is ``inf`` alone: the others keep their energies (the Recorder's ``term/*``
    still shows which term blew up), and the total is ``inf``."""
    from pcaif.core.energy import SummedEnergy
    from pcaif.core.precision import Precision

    errors = [(torch.tensor([[1e300, 0.0]]), Precision(1.0)), (torch.tensor([[1.0, 2.0]]), Precision(1.0))]
    total, energies = SummedEnergy()(errors)
    assert energies[0, 0] == float("inf") and energies[0, 1] == 2.5 and total[0] == float("inf")


def test_summed_energy_checks_the_precision_shape():
    from pcaif.core.energy import SummedEnergy
    from pcaif.core.precision import Precision

    with pytest.raises(ValueError, match="does not broadcast"):
        SummedEnergy()([(torch.zeros(2, 3), Precision(torch.ones(4), name="p"))])


@pytest.mark.parametrize("bad", [None, float("nan"), float("inf"), float("-inf")])
def test_finite_flags_equal_isfinite_of_every_tensor(bad):
    """:func:`~pcaif.core.update.finite_flags` (``isfinite(cat(…)).all()`` a list) against ``torch.isfinite(t).all()``
    of every tensor; huge finite entries (whose plain sum overflows) are finite, and tensors may differ in dtype."""
    from pcaif.core.update import finite_flags

    g = torch.Generator().manual_seed(7)
    lists = (
        [torch.randn(2, 3, generator=g), torch.full((4,), 1e308), torch.arange(3), torch.randn(5, generator=g).float()],
        [torch.randn(2, 2, 3, generator=g), torch.full((2,), -1e308)],
    )
    for which in (0, 1):  # the bad entry in the given tensors, then in the new ones
        given, new = ([t.clone() for t in tensors] for tensors in lists)
        if bad is not None:
            (given, new)[which][-1][1] = bad
        expected = [all(bool(torch.isfinite(t).all()) for t in tensors) for tensors in (given, new)]
        assert finite_flags(given, new).tolist() == expected


def test_a_compiled_step_still_refuses_a_non_finite_update():
    """The finiteness check is an output of the compiled graph: inductor must not fold it away (a sum of ``0·x``
    was folded to 0, and a compiled agent stored NaN beliefs). A NaN put in the beliefs by hand, and a NaN
    observation, are refused by the inductor-compiled step as by the eager one, and the agent is unchanged."""
    from pcaif import DivergenceError
    from pcaif.core.update import finite_flags

    compiled = torch.compile(finite_flags, backend="inductor", fullgraph=True)
    ok, bad = torch.ones(3), torch.tensor([1.0, float("nan"), float("inf")])
    assert compiled([ok, bad], [ok]).tolist() == [False, True]
    assert compiled([ok], [bad, ok]).tolist() == [True, False]

    job = get_task("reach")(resolve_config("reach", {"steps": 3}))
    agent, plant = build_job(job)
    obs = plant.reset(0)
    agent.compile_update()
    agent.step(obs)  # compiles
    name, (mu_x, mu_v) = next(iter(agent.beliefs().items()))
    nan = mu_x.clone()
    nan.view(-1)[0] = float("nan")
    agent.set_beliefs({name: (mu_x.clone(), None)})
    before = {k: v[0].clone() for k, v in agent.beliefs().items()}
    obs_bad = {k: v.clone() for k, v in obs.items()}
    key = next(iter(agent.sensors.sources))
    obs_bad[key].view(-1)[0] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        agent.step(obs_bad)
    assert all(torch.equal(agent.beliefs()[k][0], v) for k, v in before.items())
    agent.units[name]._buffers["mu_x"] = nan  # set by hand, past set_beliefs' check
    with pytest.raises(DivergenceError, match=name):
        agent.step(obs)


@pytest.mark.parametrize("k", [0, 1, 2, 3, 4])
def test_shift_by_moves_every_order_up(k):
    """``Dᵏ`` against its definition, order by order: order ``j`` of ``Dᵏ μ̃`` is ``μ⁽ʲ⁺ᵏ⁾``, zero past the last."""
    from pcaif.core.generalized import shift, shift_by

    mu = torch.randn(2, 3, 4, 2, generator=torch.Generator().manual_seed(8))
    expected = torch.stack([mu[:, j + k] if j + k < 3 else torch.zeros_like(mu[:, 0]) for j in range(3)], dim=1)
    assert torch.equal(shift_by(mu, k), expected)
    if k == 1:
        assert torch.equal(shift(mu), expected)


def test_intentions_equal_the_sum_of_their_attractors():
    """``Intentions.forward`` (matrix products) against its definition ``Σₘ vₘ (iₘ(x) − x)`` written with the
    attractors ``iₘ(x) − x`` (``eq:intention_dyn``), values and gradients (state, causes, learnable ``Wₘ``, ``bₘ``)."""
    from pcaif import Intentions

    g = torch.Generator().manual_seed(9)
    intentions = Intentions(torch.randn(3, 6, 6, generator=g), torch.randn(3, 6, generator=g), learnable=True)
    x = torch.randn(4, 2, 3, generator=g).requires_grad_()  # (B, *S), n = 6
    v = torch.randn(4, 2, 3, generator=g).requires_grad_()  # (B, Kv, M)
    weights_out = torch.randn(4, 2, 3, generator=g)
    wrt = [x, v, *intentions.parameters()]
    fast = intentions(x, v)
    expected = (v[:, 0, :, None, None] * intentions.attractors(x)).sum(1)  # Σₘ vₘ (iₘ(x) − x), (B, *S)
    assert_close(fast, expected, FAST_PATH)
    grads = torch.autograd.grad((weights_out * fast).sum(), wrt)
    for a, b in zip(grads, torch.autograd.grad((weights_out * expected).sum(), wrt), strict=True):
        assert_close(a, b, FAST_PATH)
