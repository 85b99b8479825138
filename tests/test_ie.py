"""IE modules against analytic oracles: the paper's gradients, forward kinematics, a per-link loop.

* ``∂E/∂x_parent = −T ε`` and ``∂E/∂θ = −Σ (∂T/∂θ ⊙ [x_parent εᵀ])`` for ``E = ½ |ε|²``,
  ``ε = x_e − Tᵀ x_parent`` (the gradients after ``eq:kin_lkh``), with ``∂T/∂θ`` derived by hand;
* consistent extrinsic frames equal trigonometric forward kinematics of chains and trees;
* the level-parallel energy of a tree equals a loop over links;
* invalid bodies are rejected with the offending link named;
* learnable full weights ``Tᵀ = W₀ + cos θ W_c + sin θ W_s`` start at the roto-translation, can express
  a joint offset exactly (``R(θ + δ)`` by the angle-sum identities), and are differentiated correctly
  (finite differences).
"""

from __future__ import annotations

import math

import pytest
import torch

from pcaif import planar_forward_kinematics
from pcaif.hierarchy import PlanarIE
from pcaif.kinematics import BodySpec, LinkSpec, chain, tree_forward_kinematics
from tests.common import EXACT, GRADCHECK, assert_close

D64 = torch.float64


pytestmark = pytest.mark.usefixtures("float64_default")


def random_tree(n: int, generator: torch.Generator) -> BodySpec:
    links = []
    for j in range(n):
        parent = -1 if j == 0 else int(torch.randint(0, j, (1,), generator=generator))
        links.append(LinkSpec(f"l{j}", parent, float(0.5 + torch.rand(1, generator=generator))))
    return BodySpec(links)


def dT_dtheta(theta: torch.Tensor, length: torch.Tensor) -> torch.Tensor:
    """Derivative of T(θ, l) (so that x_e = Tᵀ x_parent) by hand: (…, 4, 4)."""
    c, s = torch.cos(theta), torch.sin(theta)
    z = torch.zeros_like(c)
    # Tᵀ = [[1, 0, l c, −l s], [0, 1, l s, l c], [0, 0, c, −s], [0, 0, s, c]]; differentiate, then transpose
    dTt = torch.stack(
        [
            torch.stack([z, z, -length * s, -length * c], -1),
            torch.stack([z, z, length * c, -length * s], -1),
            torch.stack([z, z, -s, -c], -1),
            torch.stack([z, z, c, -s], -1),
        ],
        -2,
    )
    return dTt.transpose(-1, -2)


def test_ie_gradients_equal_the_closed_forms():
    g = torch.Generator().manual_seed(0)
    body = random_tree(6, g)
    ie = PlanarIE(body).to(D64)
    theta = torch.randn(3, 2, 6, generator=g, dtype=D64, requires_grad=True)
    x_e = torch.randn(3, 2, 6, 4, generator=g, dtype=D64)
    parents = ie.parent_frames(x_e).detach().requires_grad_()
    eps = x_e - ie.transform(theta, parents)
    energy = 0.5 * eps.square().sum()
    g_par, g_theta = torch.autograd.grad(energy, (parents, theta))
    T = ie.matrices(theta).detach()
    eps = eps.detach()
    assert_close(g_par, -torch.einsum("...ij,...j->...i", T, eps), EXACT)
    dT = dT_dtheta(theta.detach(), ie.lengths.to(D64))
    closed = -(dT * torch.einsum("...i,...j->...ij", parents.detach(), eps)).sum((-1, -2))
    assert_close(g_theta, closed, EXACT)


def test_matrices_and_transform_agree():
    g = torch.Generator().manual_seed(1)
    ie = PlanarIE(chain([1.0, 2.0, 0.5])).to(D64)
    theta = torch.randn(4, 1, 3, generator=g, dtype=D64)
    parents = torch.randn(4, 1, 3, 4, generator=g, dtype=D64)
    assert_close(ie.transform(theta, parents), torch.einsum("...ij,...i->...j", ie.matrices(theta), parents), EXACT)


def test_learnable_weights_start_at_the_roto_translation():
    g = torch.Generator().manual_seed(11)
    body = random_tree(5, g)
    fixed, learned = PlanarIE(body).to(D64), PlanarIE(body, learnable_weights=True).to(D64)
    assert [name for name, _ in learned.named_parameters()] == ["weights"]
    theta = torch.randn(3, 2, 5, generator=g, dtype=D64)
    parents = torch.randn(3, 2, 5, 4, generator=g, dtype=D64)
    assert_close(learned.transform(theta, parents), fixed.transform(theta, parents), EXACT)
    assert_close(learned.matrices(theta), fixed.matrices(theta), EXACT)
    with pytest.raises(ValueError, match="exclude each other"):
        PlanarIE(body, learnable_lengths=True, learnable_weights=True)


def test_weights_express_a_joint_offset_exactly():
    """cos(θ+δ) = cos θ cos δ − sin θ sin δ, sin(θ+δ) = sin θ cos δ + cos θ sin δ: mixing W_c and W_s by δ."""
    g = torch.Generator().manual_seed(12)
    body = chain([1.0, 0.7, 1.3])
    offsets = torch.tensor([0.3, -0.5, 1.1], dtype=D64)
    ie = PlanarIE(body, learnable_weights=True).to(D64)
    with torch.no_grad():
        w0, wc, ws = ie.weights.unbind(1)
        c, s = torch.cos(offsets)[:, None, None], torch.sin(offsets)[:, None, None]
        ie.weights.copy_(torch.stack([w0, c * wc + s * ws, c * ws - s * wc], 1))
    theta = torch.randn(6, 1, 3, generator=g, dtype=D64)
    _, ends = tree_forward_kinematics(theta + offsets, torch.tensor(body.lengths, dtype=D64), body.ancestors.to(D64))
    assert_close(ie.chain_from_angles(theta)[..., :2], ends, EXACT)


def test_weight_gradients_match_finite_differences():
    g = torch.Generator().manual_seed(13)
    ie = PlanarIE(random_tree(4, g), learnable_weights=True).to(D64)
    with torch.no_grad():
        ie.weights.add_(0.1 * torch.randn(ie.weights.shape, generator=g, dtype=D64))  # away from the structured start
    theta = torch.randn(2, 1, 4, generator=g, dtype=D64, requires_grad=True)
    x_e = torch.randn(2, 1, 4, 4, generator=g, dtype=D64, requires_grad=True)

    def energy(weights, theta, x_e):
        return 0.5 * (x_e - torch.func.functional_call(ie, {"weights": weights}, (theta, x_e))).square().sum()

    weights = ie.weights.detach().clone().requires_grad_()
    assert torch.autograd.gradcheck(energy, (weights, theta, x_e), **GRADCHECK)


def test_chain_frames_equal_trigonometric_forward_kinematics():
    g = torch.Generator().manual_seed(2)
    lengths = [1.0, 0.7, 1.3, 0.4, 0.9]
    ie = PlanarIE(chain(lengths), base=(0.5, -0.2, 30.0)).to(D64)
    theta = torch.randn(5, 2, 5, generator=g, dtype=D64)
    frames = ie.chain_from_angles(theta)
    shifted = theta.clone()
    shifted[..., 0] += math.radians(30.0)
    joints = planar_forward_kinematics(shifted, torch.tensor(lengths, dtype=D64))
    assert_close(frames[..., :2], joints[..., 1:, :] + torch.tensor([0.5, -0.2], dtype=D64), EXACT)
    phi = torch.cumsum(shifted, -1)
    assert_close(frames[..., 2], torch.cos(phi), EXACT)
    assert_close(frames[..., 3], torch.sin(phi), EXACT)


def test_tree_frames_equal_ancestor_sums():
    g = torch.Generator().manual_seed(3)
    body = random_tree(9, g)
    ie = PlanarIE(body).to(D64)
    theta = torch.randn(2, 3, 9, generator=g, dtype=D64)
    frames = ie.chain_from_angles(theta)
    # oracle: walk up the tree link by link
    for j in range(9):
        phi, pos, k = torch.zeros(2, 3, dtype=D64), torch.zeros(2, 3, 2, dtype=D64), j
        path = []
        while k != -1:
            path.append(k)
            k = body.parents[k]
        for k in reversed(path):
            phi = phi + theta[..., k]
            pos = pos + body.lengths[k] * torch.stack([torch.cos(phi), torch.sin(phi)], -1)
        assert_close(frames[..., j, :2], pos, EXACT)
        assert_close(frames[..., j, 2], torch.cos(phi), EXACT)
    _, ends = tree_forward_kinematics(theta, torch.tensor(body.lengths, dtype=D64), body.ancestors.to(D64))
    assert_close(ends, frames[..., :2], EXACT)


def test_level_parallel_energy_equals_a_loop_over_links():
    g = torch.Generator().manual_seed(4)
    body = random_tree(12, g)
    ie = PlanarIE(body).to(D64)
    theta = torch.randn(2, 1, 12, generator=g, dtype=D64)
    x_e = torch.randn(2, 1, 12, 4, generator=g, dtype=D64)
    parallel = 0.5 * (x_e - ie(theta, x_e)).square().sum((1, 2, 3))
    loop = torch.zeros(2, dtype=D64)
    base = ie.base.to(D64)
    for j, p in enumerate(body.parents):
        parent = base.expand(2, 1, 4) if p < 0 else x_e[:, :, p]
        c, s, length = torch.cos(theta[:, 0, j]), torch.sin(theta[:, 0, j]), body.lengths[j]
        px, py, pc, ps = parent[:, 0].unbind(-1)
        oc, os_ = c * pc - s * ps, s * pc + c * ps  # rotate the parent's orientation by θ_j
        pred = torch.stack([px + length * oc, py + length * os_, oc, os_], -1)

        loop = loop + 0.5 * (x_e[:, 0, j] - pred).square().sum(-1)
    assert_close(parallel, loop, EXACT)


@pytest.mark.parametrize(
    "links, message",
    [
        ([LinkSpec("a", -1, 1.0), LinkSpec("b", 2, 1.0), LinkSpec("c", 1, 1.0)], "parents of link 'b' form a cycle"),
        ([LinkSpec("a", -1, 1.0), LinkSpec("b", "zz", 1.0)], "link 'b' has unknown parent 'zz'"),
        ([LinkSpec("a", -1, 1.0), LinkSpec("b", 0, 0.0)], "link 'b' has non-positive length 0.0"),
        ([LinkSpec("a", -1, 1.0, limits_deg=[10, -10])], "link 'a' needs limits_deg"),
        ([LinkSpec("a", -1, 1.0), LinkSpec("a", 0, 1.0)], "link names must be unique"),
    ],
)
def test_invalid_bodies(links, message):
    with pytest.raises(ValueError, match=message):
        BodySpec(links)


def test_parents_by_name_and_leaves():
    body = BodySpec(
        [
            {"name": "torso", "parent": -1, "length": 1.0},
            {"name": "arm", "parent": "torso", "length": 1.0},
            {"name": "leg", "parent": "torso", "length": 1.0},
        ]
    )
    assert body.parents == [-1, 0, 0] and body.leaves() == [1, 2] and body.depth == 2


def test_saturating_attractor_caps_the_speed_and_is_linear_near_the_target():
    """``f = k (v − p) · min(1, s / (k |v − p|))`` for the attracted link, zero elsewhere."""
    from pcaif.hierarchy import ExtrinsicAttractor

    att = ExtrinsicAttractor([1], gain=2.0, max_speed=0.5)
    x = torch.zeros(2, 1, 2, 4)  # (B, E, L, 4)
    v = torch.tensor([[[3.0, 4.0]], [[0.1, 0.0]]]).unsqueeze(1)  # (B, Kv=1, C=1, 2): far, near
    f = att(x, v)
    assert_close(f[0, 0, 1, :2], torch.tensor([0.3, 0.4]))  # speed 0.5 along (3, 4)/5
    assert_close(f[1, 0, 1, :2], torch.tensor([0.2, 0.0]))  # k |v − p| = 0.2 < s: linear
    assert_close(f[:, 0, 0], torch.zeros(2, 4))
    assert_close(f[:, 0, 1, 2:], torch.zeros(2, 2))
    with pytest.raises(ValueError, match="max_speed"):
        ExtrinsicAttractor([0], max_speed=0.0)


def test_extrinsic_attractor_target_is_given_unless_asked():
    """Default: the attractor's energy has no gradient on the target cause; ``detach_target=False`` restores
    it, with the closed form ``∂/∂v ½|f|² = k f`` for ``f = k (v − p)``."""
    from pcaif.hierarchy import ExtrinsicAttractor

    x = torch.zeros(1, 1, 1, 4, requires_grad=True)
    v = torch.tensor([[[[0.3, -0.4]]]], requires_grad=True)  # (B, Kv, C, 2)
    f = ExtrinsicAttractor([0], gain=2.0)(x, v)
    assert torch.autograd.grad(f.square().sum() / 2, v, allow_unused=True)[0] is None
    f = ExtrinsicAttractor([0], gain=2.0, detach_target=False)(x, v)
    (grad_v,) = torch.autograd.grad(f.square().sum() / 2, v)
    assert_close(grad_v[0, 0, 0], 2.0 * f[0, 0, 0, :2].detach())


def test_repulsion_pushes_out_of_the_disc_and_does_not_move_the_obstacle_belief():
    """A link end inside the disc is pushed along ``(p − o)/|p − o|`` by ``k (1 − |p − o|/r)``; the
    obstacle is given, so the repulsion's energy has no gradient on its cause."""
    from pcaif.hierarchy import Repulsion

    rep = Repulsion([0], radius=1.0, gain=2.0, parent_index=torch.tensor([0]))
    x = torch.zeros(1, 1, 1, 4)
    x[0, 0, 0, :2] = torch.tensor([2.0, 0.0])  # one link from the base (0, 0) to (2, 0)
    x.requires_grad_(True)
    v = torch.tensor([[[[2.5, 0.0]]]], requires_grad=True)  # (B, Kv, C, 2): the obstacle at (2.5, 0)
    f = rep(x, v)
    # the closest point is the end (t = 1): |p − o| = 0.5 → 2 · 0.5 along −x, all of it on the end
    assert_close(f[0, 0, 0, :2], torch.tensor([-1.0, 0.0]).to(f))
    grad_x, grad_v = torch.autograd.grad(f.square().sum(), (x, v), allow_unused=True)
    assert grad_v is None and torch.count_nonzero(grad_x) > 0


def test_repulsion_acts_where_a_link_crosses_the_disc_and_shares_the_push_between_its_ends():
    """Two links (0,0)→(4,0)→(4,4); an obstacle at (1, 0.5), radius 1, gain 2, next to the first link's
    quarter point: closest point (1, 0), t = 1/4, |c − o| = 0.5 → push 2 · 0.5 = 1 along −y, 1/4 on the
    first link's end (also the second link's start), 3/4 on the base (fixed). The second link is far."""
    from pcaif.hierarchy import Repulsion

    rep = Repulsion([0], radius=1.0, gain=2.0, parent_index=torch.tensor([0, 1]))
    x = torch.zeros(1, 1, 2, 4)
    x[0, 0, 0, :2] = torch.tensor([4.0, 0.0])
    x[0, 0, 1, :2] = torch.tensor([4.0, 4.0])
    v = torch.tensor([[[[1.0, 0.5]]]])
    f = rep(x, v)
    assert_close(f[0, 0, 0, :2], torch.tensor([0.0, -0.25]))
    assert_close(f[0, 0, 1], torch.zeros(4))
    assert_close(f[0, 0, 0, 2:], torch.zeros(2))
    # an end inside the disc, but a sampled-points scheme would miss a crossing link: here the middle
    # of a link 8 long passes 0.5 from the obstacle while its end and mid-point are 2 and more away
    x[0, 0, 0, :2] = torch.tensor([8.0, 0.0])
    x[0, 0, 1, :2] = torch.tensor([8.0, 8.0])
    v = torch.tensor([[[[2.0, 0.5]]]])
    f = rep(x, v)  # t = 1/4 again: 1/4 of the push on the end
    assert_close(f[0, 0, 0, :2], torch.tensor([0.0, -0.25]))
    # an obstacle at (4.5, 0), nearest the elbow (4, 0): the first link's end (t = 1) takes the whole push
    # 2 · 0.5 = 1 along −x; the second link (t = 0) leaves its start alone, so the elbow is pushed once
    x[0, 0, 0, :2] = torch.tensor([4.0, 0.0])
    x[0, 0, 1, :2] = torch.tensor([4.0, 4.0])
    f = rep(x, torch.tensor([[[[4.5, 0.0]]]]))
    assert_close(f[0, 0, 0, :2], torch.tensor([-1.0, 0.0]))
    assert_close(f[0, 0, 1, :2], torch.zeros(2))


def test_joint_limits_prior_is_a_one_sided_wall():
    """``E = ½ Π (θ − clamp(θ, lo, hi))²``: zero with no gradient inside the limits, ``Π (θ − bound)`` outside
    (by hand), only on the order-0 angles of the limited entity."""
    from pcaif import Precision, Prior, Unit
    from pcaif.hierarchy import JointLimits

    lo, hi = torch.tensor([-1.0, 0.0, -0.5]), torch.tensor([1.0, 2.0, 0.5])
    unit = Unit("intrinsic", (2, 3), orders=2, prior_x=Prior(Precision(4.0), mean=JointLimits(lo, hi)))
    mu = torch.tensor([[[0.3, 1.0, 0.0], [5.0, 5.0, 5.0]], [[9.0, 9.0, 9.0], [9.0, 9.0, 9.0]]]).unsqueeze(0)  # (1, K, E, L)
    mu[0, 0, 0] = torch.tensor([1.5, -0.25, 0.2])  # entity 0: joint 0 above, joint 1 below, joint 2 inside
    mu.requires_grad_(True)
    energy = unit.energy_terms(mu, None, {}, {"intrinsic": (mu, None)})["prior_x"]
    (grad,) = torch.autograd.grad(energy.sum(), mu)
    expected = torch.zeros_like(mu)
    expected[0, 0, 0] = 4.0 * torch.tensor([1.5 - 1.0, -0.25 - 0.0, 0.0])
    assert_close(grad, expected)
    with pytest.raises(ValueError, match="lower < upper"):
        JointLimits([0.0, 1.0], [1.0, 0.5])


def test_orientation_hold_errors_are_the_orientation_and_its_velocity():
    """Prior errors of :class:`OrientationHold`: ``φ_j − φ*`` (wrapped) and ``φ_j'`` at the held joint, zero
    elsewhere, for a random tree (``φ_j`` = sum of the angles of ``j`` and its ancestors, by hand)."""
    from pcaif.hierarchy import OrientationHold

    gen = torch.Generator().manual_seed(3)
    body = random_tree(6, gen)
    held, target = 5, 0.4
    hold = OrientationHold(body.ancestors, [held], [target], base=0.1)
    mu = torch.randn(3, 2, 1, 6, generator=gen, dtype=D64)  # (B, K, E, L)
    eta = hold({"intrinsic": (mu, None)})
    err = mu - eta
    chain_of = [j for j in range(6) if body.ancestors[held, j]]  # held link and its ancestors, by hand
    phi = 0.1 + mu[:, 0, 0, chain_of].sum(-1)
    wrapped = torch.atan2(torch.sin(phi - target), torch.cos(phi - target))
    assert_close(err[:, 0, 0, held], wrapped)
    assert_close(err[:, 1, 0, held], mu[:, 1, 0, chain_of].sum(-1))
    others = [j for j in range(6) if j != held]
    assert_close(err[:, :, 0, others], torch.zeros(3, 2, 5, dtype=D64))


@pytest.mark.parametrize("kind", ["line", "circle"])
def test_path_attractors_follow_the_tangent_and_pull_back(kind):
    """``f = s t + k (c − p)`` on the moved link only: a line along +x through (0, 1), a circle of radius 2
    around the origin (counter-clockwise), at points computed by hand."""
    from pcaif.hierarchy import CircleAttractor, LineAttractor

    x = torch.zeros(1, 1, 3, 4, dtype=D64)
    if kind == "line":
        att = LineAttractor(1, origin=[0.0, 1.0], direction=[2.0, 0.0], speed=0.5, gain=2.0)
        x[0, 0, 1, :2] = torch.tensor([3.0, 1.5])  # closest (3, 1), tangent (1, 0)
        expected = torch.tensor([0.5, 2.0 * -0.5])
    else:
        att = CircleAttractor(1, centre=[0.0, 0.0], radius=2.0, speed=0.5, gain=2.0)
        x[0, 0, 1, :2] = torch.tensor([3.0, 0.0])  # closest (2, 0), tangent (0, 1)
        expected = torch.tensor([2.0 * -1.0, 0.5])
    f = att(x, None)
    assert_close(f[0, 0, 1, :2], expected.to(D64))
    assert torch.count_nonzero(f[0, 0, [0, 2]]) == 0 and torch.count_nonzero(f[0, 0, 1, 2:]) == 0
    with pytest.raises(ValueError, match="direction"):
        LineAttractor(0, [0.0, 0.0], [0.0, 0.0], speed=1.0)
    with pytest.raises(ValueError, match="radius"):
        CircleAttractor(0, [0.0, 0.0], radius=0.0, speed=1.0)


def test_link_attractor_pulls_one_link_to_another_and_not_the_other_way():
    """``f_i = k (p_j − p_i)`` on link ``i`` only; the target link is given (no gradient through it)."""
    from pcaif.hierarchy import LinkAttractor

    att = LinkAttractor(0, 2, gain=0.5)
    x = torch.zeros(1, 1, 3, 4, dtype=D64)
    x[0, 0, 0, :2] = torch.tensor([1.0, 1.0])
    x[0, 0, 2, :2] = torch.tensor([3.0, -1.0])
    x.requires_grad_(True)
    f = att(x, None)
    assert_close(f[0, 0, 0, :2], torch.tensor([1.0, -1.0], dtype=D64))
    assert torch.count_nonzero(f[0, 0, 1:]) == 0 and torch.count_nonzero(f[0, 0, 0, 2:]) == 0
    (grad,) = torch.autograd.grad(f.sum(), x)
    assert torch.count_nonzero(grad[0, 0, 2]) == 0


def _one_link_beliefs(angle: float, obstacle: tuple[float, float], velocity: float = 0.0):
    """Beliefs of a one-link arm (length 2) at ``angle``, its frame consistent, and one obstacle cause."""
    ie = PlanarIE(chain([2.0], [0.0]))
    theta = torch.tensor([[[[angle]], [[velocity]]]])  # (B, K, E, L)
    frames = ie.chain_from_angles(theta[:, 0])  # (B, E, L, 4)
    motion = torch.func.jvp(ie.chain_from_angles, (theta[:, 0],), (theta[:, 1],))[1]
    mu_e = torch.stack([frames, motion], dim=1)  # (B, K, E, L, 4)
    mu_v = torch.tensor(obstacle).view(1, 1, 1, 2)  # (B, Kv, C, 2)
    return ie, {"intrinsic": (theta, None), "extrinsic": (mu_e, mu_v)}


def test_obstacle_depth_is_the_radius_minus_the_distance_to_the_closest_point():
    """A link from (0, 0) to (2, 0): an obstacle at (1, 0.5) with r = 1 is 0.5 from the point (1, 0), so
    the depth is 0.5 (by hand) for the frames and for the angles' kinematics alike; one at (3, 0) with
    r = 1.5 is 1 from the end, depth 0.5; one at (1, 2) is outside the disc, depth 0."""
    from pcaif.hierarchy import ObstacleDepth

    for obstacle, radius, expected in (((1.0, 0.5), 1.0, 0.5), ((3.0, 0.0), 1.5, 0.5), ((1.0, 2.0), 1.0, 0.0)):
        ie, beliefs = _one_link_beliefs(0.0, obstacle)
        depth = ObstacleDepth([0], [radius], ie)(beliefs)  # (B, sources, L, O)
        assert depth.shape == (1, 2, 1, 1)
        assert_close(depth, torch.full_like(depth, expected))


def test_obstacle_constraint_gradients_and_motion_term_match_finite_differences():
    """The constraint's energy is differentiated correctly (``gradcheck``), and its second order is the
    derivative of the depth along the beliefs' motion: ``(c(μ + h μ') − c(μ − h μ')) / 2h``."""
    from pcaif import Constraint, Precision
    from pcaif.hierarchy import ObstacleDepth

    ie, beliefs = _one_link_beliefs(0.3, (1.2, 0.9), velocity=0.7)
    con = Constraint(ObstacleDepth([0], [1.0], ie), Precision(torch.tensor([3.0, 2.0]).view(2, 1, 1, 1)), orders=2)
    err = con.error(beliefs)  # (B, 2, sources, L, O)
    assert float(err[0, 0].min()) > 0  # inside the disc, so the check is not of a flat zero
    h = 1e-6
    moved = [
        {n: (x + s * h * torch.cat([x[:, 1:], torch.zeros_like(x[:, :1])], 1), v) for n, (x, v) in beliefs.items()}
        for s in (1, -1)
    ]
    fd = (con.fn(moved[0]) - con.fn(moved[1])) / (2 * h)
    assert_close(err[:, 1], fd, GRADCHECK)
    theta, mu_e = beliefs["intrinsic"][0].requires_grad_(), beliefs["extrinsic"][0].requires_grad_()
    obstacle = beliefs["extrinsic"][1]

    def energy(theta, mu_e):
        return con.precision.energy(con.error({"intrinsic": (theta, None), "extrinsic": (mu_e, obstacle)}))

    assert torch.autograd.gradcheck(energy, (theta, mu_e), eps=GRADCHECK["eps"], atol=GRADCHECK["atol"])


def test_obstacle_constraint_pushes_the_angles_out_of_the_disc_and_leaves_the_obstacle_alone():
    """Descending the energy of the angles' kinematics alone moves the link out of the disc, and the
    obstacle belief gets no gradient (it is given)."""
    from pcaif import Constraint, Precision
    from pcaif.hierarchy import ObstacleDepth

    ie, beliefs = _one_link_beliefs(0.3, (1.2, 0.9))
    con = Constraint(ObstacleDepth([0], [1.0], ie, sources=["angles"]), Precision(1.0))
    theta = beliefs["intrinsic"][0].clone().requires_grad_()
    mu_v = beliefs["extrinsic"][1].clone().requires_grad_()
    for _ in range(200):
        e = con.precision.energy(con.error({"intrinsic": (theta, None), "extrinsic": (beliefs["extrinsic"][0], mu_v)}))
        g_theta, g_v = torch.autograd.grad(e.sum(), (theta, mu_v), allow_unused=True)
        assert g_v is None
        theta = (theta - 0.5 * g_theta).detach().requires_grad_()
    # the link rotates clockwise, away from the obstacle above it, until it is out of the disc
    assert float(theta.detach()[0, 0, 0, 0]) < 0.3
    assert float(con.fn({"intrinsic": (theta.detach(), None), "extrinsic": beliefs["extrinsic"]}).max()) < 1e-3


def test_obstacle_depth_and_constraint_reject_bad_arguments():
    from pcaif import Constraint, Precision
    from pcaif.hierarchy import ObstacleDepth

    ie = PlanarIE(chain([2.0], [0.0]))
    with pytest.raises(ValueError, match="one radius > 0 per obstacle"):
        ObstacleDepth([0, 1], [1.0], ie)
    with pytest.raises(ValueError, match="one radius > 0"):
        ObstacleDepth([0], [0.0], ie)
    with pytest.raises(ValueError, match="sources must be some of"):
        ObstacleDepth([0], [1.0], ie, sources=["joints"])
    with pytest.raises(ValueError, match="orders must be 1 or 2"):
        Constraint(lambda b: b, Precision(1.0), orders=3)
