"""Posture planning (``pcaif.hierarchy.planning``) against oracles written here from the maths.

* :class:`PosturePlanner` on scenes whose straight joint-space path sweeps a link through a disc: the plan
  starts at the start, puts the hand on the target (trigonometric forward kinematics), clears the disc
  along a dense interpolation of its waypoints (a point-to-segment distance written here), stays in the
  joint limits, reports a clearance its own sampling can only overestimate by a Lipschitz bound, and plans
  every batch element on its own;
* ``PosturePlanner.clearance`` equals a hand-written signed distance of every link from every disc;
* :class:`PosturePath` equals the docstring's carrot-and-pull formula, evaluated by hand on an L-shaped
  path, puts it on its entity only, and has the Jacobian of a pull toward a carrot taken as given;
* bad arguments raise ``ValueError`` naming the field.
"""

from __future__ import annotations

import math

import pytest
import torch

from pcaif import planar_forward_kinematics
from pcaif.hierarchy import PlanarIE, PosturePath, PosturePlanner
from pcaif.kinematics import chain
from tests.common import EXACT, GRADCHECK, assert_close

D64 = torch.float64

# PosturePath.set_path converts waypoints to the default dtype: float64 here, so the oracles are exact
pytestmark = pytest.mark.usefixtures("float64_default")

LENGTHS = [1.0, 0.8, 0.6]


def arm() -> PlanarIE:
    return PlanarIE(chain(LENGTHS)).double()


def segment_distance(a: torch.Tensor, b: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
    """Distance from ``p`` to the segment ``[a, b]`` (broadcast, ``(..., 2)`` → ``(...)``), by cases: beyond
    either end the distance to that end, otherwise the perpendicular one |(b − a) × (p − a)| / |b − a|."""
    d, q = b - a, p - a
    along = (q * d).sum(-1) / d.square().sum(-1)
    perpendicular = (d[..., 0] * q[..., 1] - d[..., 1] * q[..., 0]).abs() / d.norm(dim=-1)
    before, after = q.norm(dim=-1), (p - b).norm(dim=-1)
    return torch.where(along <= 0, before, torch.where(along >= 1, after, perpendicular))


def signed_clearance(postures: torch.Tensor, centres: torch.Tensor, radii: torch.Tensor) -> torch.Tensor:
    """``(..., L)`` postures, ``(O, 2)`` centres → ``(..., L, O)``: distance of each link from each disc's edge."""
    joints = planar_forward_kinematics(postures, torch.tensor(LENGTHS, dtype=D64))  # (..., L + 1, 2): base first
    a, b = joints[..., :-1, None, :], joints[..., 1:, None, :]  # (..., L, 1, 2)
    return segment_distance(a, b, centres) - radii


def interpolate(path: torch.Tensor, per_step: int) -> torch.Tensor:
    """``(K + 1, L)`` → ``(K · per_step + 1, L)``: postures at s = i / per_step along every linear step."""
    s = torch.arange(per_step, dtype=D64)[:, None] / per_step
    steps = [path[k] + s * (path[k + 1] - path[k]) for k in range(len(path) - 1)]
    return torch.cat(steps + [path[-1:]])


# two scenes: the hand swings at a fixed elbow bend (0) or while bending (1) through a disc centred on where
# the straight joint-space path puts the hand halfway
START = torch.tensor([[0.0, 0.4, 0.4], [-0.3, 0.5, 0.5]], dtype=D64)
GOAL_POSTURE = torch.tensor([[1.4, 0.4, 0.4], [1.2, 1.0, 0.8]], dtype=D64)
RADIUS, MARGIN = 0.3, 0.05
LOWER, UPPER = [-1.0, -0.5, -0.5], [2.0, 1.2, 0.7]  # the upper limits of joints 2 and 3 bind (checked below)
PLAN = {"waypoints": 10, "samples": 4, "restarts": 4, "iters": 100, "max_step": 0.3, "seed": 0}
FINE = 4 * PLAN["samples"]  # the planner checks its chosen path at this many postures a step
DENSE = 3 * FINE  # ours: a superset of the planner's postures


def scenes() -> tuple[torch.Tensor, torch.Tensor]:
    lengths = torch.tensor(LENGTHS, dtype=D64)
    target = planar_forward_kinematics(GOAL_POSTURE, lengths)[:, -1]  # (B, 2)
    obstacles = planar_forward_kinematics(0.5 * (START + GOAL_POSTURE), lengths)[:, -1:]  # (B, 1, 2)
    return target, obstacles


def test_planned_path_clears_the_obstacle_and_reaches_the_target():
    target, obstacles = scenes()
    radii = torch.tensor([RADIUS], dtype=D64)
    lengths = torch.tensor(LENGTHS, dtype=D64)
    for b in range(2):  # the premise: the straight path hits the disc (the hand passes through its centre)
        straight = torch.stack([START[b], GOAL_POSTURE[b]])
        assert signed_clearance(interpolate(straight, 400), obstacles[b], radii).min() < -0.25
        assert signed_clearance(START[b], obstacles[b], radii).min() > 0.5  # and the start is clear
    free = PosturePlanner(arm(), -1, [RADIUS], MARGIN, **PLAN)(START, target, obstacles)
    upper = torch.tensor(UPPER, dtype=D64)
    assert bool((free.waypoints > upper).any()), "premise: without limits the plan leaves them"

    planner = PosturePlanner(arm(), -1, [RADIUS], MARGIN, LOWER, UPPER, **PLAN)
    plan = planner(START, target, obstacles)
    assert plan.waypoints.shape == (2, PLAN["waypoints"] + 1, 3)
    assert plan.clearance.shape == plan.reach_error.shape == plan.energy.shape == (2,)
    assert torch.equal(plan.waypoints[:, 0], START)
    assert bool((plan.waypoints >= torch.tensor(LOWER, dtype=D64)).all() and (plan.waypoints <= upper).all())
    for b in range(2):
        path = plan.waypoints[b]
        hand = planar_forward_kinematics(path[-1], lengths)[-1]
        # the goal is a penalty (weight 1e5) traded against the margin: reached to well under a link's 1 %
        assert (hand - target[b]).norm() < 5e-3
        assert_close(plan.reach_error[b], (hand - target[b]).norm(), EXACT)
        dense = signed_clearance(interpolate(path, DENSE), obstacles[b], radii).min()
        assert dense > 0, f"scene {b}: a link enters the disc along the plan (clearance {dense.item():.4f})"
        # our postures include the planner's, so its clearance is never below ours; it can miss a dip between
        # its postures, at most half its spacing away: the clearance is Lipschitz in θ with constant
        # Σl · √L (a joint moves every point beyond it by at most Σl |dθ|)
        lipschitz = sum(LENGTHS) * math.sqrt(len(LENGTHS))
        miss = lipschitz * (path[1:] - path[:-1]).norm(dim=-1).max() / (2 * FINE)
        assert dense <= plan.clearance[b] + EXACT["atol"]
        assert plan.clearance[b] - dense <= miss
    # batched elements are planned independently (Adam is elementwise and the summed energy's gradient is each
    # element's own; the restarts' bends do not depend on the batch): scene 1 alone agrees up to rounding
    alone = planner(START[1:], target[1:], obstacles[1:])
    assert_close(alone.waypoints[0], plan.waypoints[1], EXACT)
    assert_close(alone.clearance[0], plan.clearance[1], EXACT)
    assert_close(alone.energy[0], plan.energy[1], EXACT)
    assert (plan.waypoints[0, -1] - plan.waypoints[1, -1]).norm() > 0.1  # two scenes, two answers


def test_clearance_is_the_signed_distance_of_every_link():
    g = torch.Generator().manual_seed(3)
    radii = torch.tensor([0.3, 0.15], dtype=D64)
    planner = PosturePlanner(arm(), -1, radii.tolist())
    postures = math.pi * (2 * torch.rand(2, 5, 3, generator=g, dtype=D64) - 1)  # (N, P, L)
    obstacles = 2 * (2 * torch.rand(2, 2, 2, generator=g, dtype=D64) - 1)  # (N, O, 2)
    # obstacle 0 of element 0: 0.1 off the middle of link 1 at posture 0, so that link is 0.2 inside it
    joints = planar_forward_kinematics(postures[0, 0], torch.tensor(LENGTHS, dtype=D64))
    direction = (joints[2] - joints[1]) / LENGTHS[1]
    obstacles[0, 0] = 0.5 * (joints[1] + joints[2]) + 0.1 * torch.stack([-direction[1], direction[0]])
    got = planner.clearance(postures, obstacles)
    assert got.shape == (2, 5, 3, 2)
    expected = torch.stack([signed_clearance(postures[n], obstacles[n], radii) for n in range(2)])
    assert_close(got, expected, EXACT)
    assert_close(got[0, 0, 1, 0], torch.tensor(-0.2, dtype=D64), EXACT)
    assert bool((expected > 0).any()) and bool((expected < 0).any())  # both signs are exercised


def test_contact_and_margin_terms_are_the_penalties_of_the_signed_clearance():
    """``contact = Σ relu(−c)²`` and ``narrow = Σ relu(m − c)²`` over the densified path's postures, links and
    obstacles, ``c`` the signed clearance written out in this file; values and gradients. The planner computes both
    with their graph only at postures near an obstacle, and exactly zero elsewhere."""
    g = torch.Generator().manual_seed(0)
    radii = torch.tensor([RADIUS, 0.2], dtype=D64)
    planner = PosturePlanner(arm(), -1, radii.tolist(), MARGIN, LOWER, UPPER, waypoints=6, samples=4, restarts=2, iters=10)
    n = 5
    path = (torch.rand(n, 7, 3, generator=g, dtype=D64) * 2 - 0.5).requires_grad_()
    obstacles = torch.rand(n, 2, 2, generator=g, dtype=D64) * 2 - 0.5
    terms = planner.terms(path, torch.rand(n, 2, generator=g, dtype=D64), obstacles)
    dense = planner.dense(path, 4)
    clearance = torch.stack([signed_clearance(dense[i], obstacles[i], radii) for i in range(n)])
    expected = {
        "contact": torch.relu(-clearance).square().sum((1, 2, 3)),
        "narrow": torch.relu(MARGIN - clearance).square().sum((1, 2, 3)),
    }
    far = clearance.amin((2, 3)) > MARGIN  # (N, P): postures clear of every obstacle by more than the margin
    assert bool((clearance < 0).any()) and bool(far.any())  # contact, and postures where both terms are zero
    for key, value in expected.items():
        assert_close(terms[key], value, EXACT, key)
        (got,) = torch.autograd.grad(terms[key].sum(), path, retain_graph=True)
        (want,) = torch.autograd.grad(value.sum(), path, retain_graph=True)
        assert_close(got, want, EXACT, f"∂{key}/∂path")


def adam_with_linear_decay(planner: PosturePlanner, start, target, obstacles, iters: int) -> torch.Tensor:
    """The planner's algorithm with ``torch.optim.Adam``, written here: for every restart, Adam (``torch.optim.Adam``) with a rate
    decaying linearly to zero, on the final posture alone and then on the whole path from the straight
    line bent at its middle, each step projected into the limits; the restart without contact and of
    the lowest energy (at four times the samples) is kept. ``(B, K + 1, L)``."""
    r, b = planner.restarts, start.shape[0]
    targets, obs, bends = target.repeat(r, 1), obstacles.repeat(r, 1, 1), planner.bends(start)
    fixed = start.repeat(r, 1).unsqueeze(1)
    lo, hi = planner.limits

    def descend(params, energy):
        optimizer = torch.optim.Adam([params], lr=planner.lr)
        for i in range(iters):
            optimizer.param_groups[0]["lr"] = planner.lr * (1 - i / iters)
            (params.grad,) = torch.autograd.grad(energy(params).sum(), params)
            optimizer.step()
            with torch.no_grad():
                params.copy_(torch.maximum(torch.minimum(params, hi), lo))

    with torch.enable_grad():
        final = (fixed[:, 0] + bends).requires_grad_(True)
        descend(final, lambda th: planner.energy(planner.terms(th.unsqueeze(1), targets, obs)))
        s = torch.linspace(0, 1, planner.waypoints + 1, dtype=D64)[1:, None]
        free = fixed + s * (final.detach().unsqueeze(1) - fixed) + torch.sin(torch.pi * s) * bends.unsqueeze(1)
        free.requires_grad_(True)
        descend(free, lambda th: planner.energy(planner.terms(torch.cat([fixed, th], 1), targets, obs)))
    paths = torch.cat([fixed, free.detach()], 1)
    terms = planner.terms(paths, targets, obs, samples=4 * planner.samples)
    best = planner.select(planner.energy(terms).view(r, b), (terms["clearance"] <= 0).view(r, b))
    return paths[best * b + torch.arange(b)]


def test_written_out_adam_equals_torch_optim_adam():
    """The planner's Adam is ``torch.optim.Adam``'s update written out (it avoids the optimiser's import of
    ``torch._dynamo``): on the two scenes of the first test, the chosen paths of both agree to rounding."""
    target, obstacles = scenes()
    planner = PosturePlanner(arm(), -1, [RADIUS], MARGIN, LOWER, UPPER, **PLAN, prune=False)
    plan = planner(START, target, obstacles)
    assert_close(plan.waypoints, adam_with_linear_decay(planner, START, target, obstacles, PLAN["iters"]), EXACT)


def test_halving_the_restarts_keeps_the_path_the_full_descent_chooses():
    """Each restart descends on its own (Adam is elementwise, each energy its own), so a restart that survives
    the halving follows the same path as in the full descent: where the full descent's choice survives, both
    plans agree to rounding. 12 restarts halve to 6, 3, 2 and 1 (rounded up) over the descent."""
    target, obstacles = scenes()
    settings = PLAN | {"restarts": 12}
    full = PosturePlanner(arm(), -1, [RADIUS], MARGIN, LOWER, UPPER, **settings, prune=False)(START, target, obstacles)
    planner = PosturePlanner(arm(), -1, [RADIUS], MARGIN, LOWER, UPPER, **settings)
    assert [kept for _, kept in planner.rounds()] == [6, 3, 2, 1, 1]
    steps = [step for rounds, _ in planner.rounds() for step in rounds]
    assert steps == list(range(PLAN["iters"]))  # every step once, in order: the same learning-rate schedule
    plan = planner(START, target, obstacles)
    for field in ("waypoints", "clearance", "reach_error", "energy"):
        assert_close(getattr(plan, field), getattr(full, field), EXACT)


def test_keep_best_takes_the_selected_restart_then_the_lowest_energies():
    """Against a sort written here: per batch element (column), the row :meth:`select` would choose (the lowest
    energy without contact), then the rows of the lowest energies (NaN last), stored restart-major (``r · B + b``)."""
    energy = torch.tensor([[3.0, 0.5], [1.0, float("nan")], [2.0, 0.1], [0.0, 0.7]])  # (R = 4, B = 2)
    contact = torch.tensor([[False, False], [False, False], [False, True], [True, False]])
    rows = PosturePlanner.keep_best(energy, contact, 3).tolist()
    expected = [[], []]
    for b in range(2):
        clear = [(e, r) for r, e in enumerate(energy[:, b].tolist()) if not contact[r, b]]
        chosen = min(clear, key=lambda er: math.inf if math.isnan(er[0]) else er[0])[1]
        others = sorted((math.inf if math.isnan(e) else e, r) for r, e in enumerate(energy[:, b].tolist()) if r != chosen)
        expected[b] = [chosen] + [r for _, r in others]
    assert rows == [expected[b][rank] * 2 + b for rank in range(3) for b in range(2)]
    assert rows == [1 * 2 + 0, 0 * 2 + 1, 3 * 2 + 0, 2 * 2 + 1, 2 * 2 + 0, 3 * 2 + 1]


def test_segments_equal_the_repeated_transforms_on_a_tree_with_a_moved_base():
    """The planner's closed-form segments (``φ = φ₀ + A θ``) against :meth:`PlanarIE.chain_from_angles` and its
    parent frames, on a 5-link tree (two branches) whose base is moved and turned."""
    from pcaif.kinematics import BodySpec, LinkSpec

    lengths = {"a": (-1, 0.9), "b": (0, 0.5), "c": (0, 0.7), "d": (2, 0.3), "e": (-1, 0.4)}  # name: (parent, length)
    body = BodySpec([LinkSpec(name, parent, length) for name, (parent, length) in lengths.items()])
    ie = PlanarIE(body, base=(0.3, -0.2, 25.0)).double()
    postures = math.pi * (2 * torch.rand(3, 7, 5, generator=torch.Generator().manual_seed(2), dtype=D64) - 1)
    starts, ends = PosturePlanner(ie, -1, [0.1]).segments(postures)
    frames = ie.chain_from_angles(postures)
    assert_close(ends, frames[..., :2], EXACT)
    assert_close(starts, ie.parent_frames(frames)[..., :2], EXACT)


# an L-shaped path in 2-D joint space: 2 along θ₁, then 1 along θ₂ (length S = 3)
L_PATH = torch.tensor([[0.0, 0.0], [2.0, 0.0], [2.0, 1.0]], dtype=D64)
SPEED, GAIN = 0.5, 2.0  # the carrot is 2 s / k = 0.5 ahead


def pull(theta: list[float], carrot: list[float]) -> torch.Tensor:
    """``k (g − θ)`` with its norm capped at the speed."""
    u = GAIN * (torch.tensor(carrot, dtype=D64) - torch.tensor(theta, dtype=D64))
    return u * min(1.0, SPEED / float(u.norm()))


# θ, then its carrot g worked out by hand: the closest point (arc length σ), then the point at min(σ + 0.5, 3)
CASES = [
    ([0.5, 0.3], [1.0, 0.0]),  # closest (0.5, 0), σ 0.5; |u| 1.17 > s
    ([1.7, -0.2], [2.0, 0.2]),  # first leg (0.2 away; the corner is 0.36 away), σ 1.7: 0.2 up the second leg
    ([2.1, 0.4], [2.0, 0.9]),  # second leg (2, 0.4), σ 2.4
    ([2.05, 0.9], [2.0, 1.0]),  # σ 2.9: the end; |u| = 0.22 < s, the linear attractor
    ([2.2, 1.3], [2.0, 1.0]),  # past the end: closest (2, 1), σ = S
    ([-0.3, 0.1], [0.5, 0.0]),  # before the start: closest (0, 0), σ 0
]


def test_posture_path_follows_the_carrot_by_hand():
    g = torch.Generator().manual_seed(5)
    follow = PosturePath(L_PATH, SPEED, GAIN, entity=1)
    x = torch.randn(len(CASES), 3, 2, generator=g, dtype=D64)  # (B, E, L): entities 0 and 2 are bystanders
    x[:, 1] = torch.tensor([theta for theta, _ in CASES], dtype=D64)
    out = follow(x)
    assert out.shape == x.shape
    assert torch.equal(out[:, [0, 2]], torch.zeros_like(out[:, [0, 2]]))
    assert_close(out[:, 1], torch.stack([pull(theta, carrot) for theta, carrot in CASES]), EXACT)
    assert_close(out[3, 1], GAIN * (L_PATH[-1] - x[3, 1]), EXACT)  # near the end and slower than s: k (w_K − θ)
    assert_close(out[3, 1], torch.tensor([-0.1, 0.2], dtype=D64), EXACT)
    assert_close(out[1, 1], torch.tensor([0.3, 0.4], dtype=D64), EXACT)  # u = (0.6, 0.8), |u| = 1 = 2 s
    assert float(out[:, 1].norm(dim=-1).max()) <= SPEED + EXACT["atol"]

    # per-element paths (B, K + 1, L) in 3-D, then a shared one from set_path; s 0.2, k 1: the carrot 0.4 ahead
    paths = torch.zeros(2, 2, 3, dtype=D64)
    paths[0, 1, 0], paths[1, 1, 2] = 1.0, 2.0  # element 0 along θ₁ to 1, element 1 along θ₃ to 2
    follow = PosturePath(paths, 0.2, 1.0)
    theta = torch.tensor([[0.3, 0.1, 0.0], [0.05, 0.0, 1.9]], dtype=D64)
    u0 = torch.tensor([0.4, -0.1, 0.0], dtype=D64)  # carrot (0.7, 0, 0)
    expected = torch.stack([u0 * 0.2 / u0.norm(), torch.tensor([-0.05, 0.0, 0.1], dtype=D64)])  # (0, 0, 2): |u| 0.11 < 0.2
    assert_close(follow(theta[:, None])[:, 0], expected, EXACT)
    follow.set_path(paths[1])  # both elements now follow element 1's path
    u = torch.tensor([-0.3, -0.1, 0.4], dtype=D64)  # element 0: closest (0, 0, 0), carrot (0, 0, 0.4)
    assert_close(follow(theta[:, None])[:, 0], torch.stack([u * 0.2 / u.norm(), expected[1]]), EXACT)


def test_posture_path_jacobian_takes_the_carrot_as_given():
    follow = PosturePath(L_PATH, SPEED, GAIN)
    eye = torch.eye(2, dtype=D64)
    for theta, carrot in CASES:
        x = torch.tensor([[theta]], dtype=D64)
        jac = torch.autograd.functional.jacobian(follow, x)[0, 0, :, 0, 0]  # (L, L)
        u = GAIN * (torch.tensor(carrot, dtype=D64) - x[0, 0])
        if float(u.norm()) <= SPEED:  # f = k (g − θ)
            expected = -GAIN * eye
        else:  # f = s u / |u|: −k s / |u| (I − û ûᵀ)
            hat = u / u.norm()
            expected = -GAIN * SPEED / u.norm() * (eye - torch.outer(hat, hat))
        assert_close(jac, expected, EXACT)
    # finite differences see the carrot move with θ: they agree only where it is locally fixed, at the
    # path's end (σ + 2 s / k > S), with and without the cap
    for theta in ([2.05, 0.9], [2.2, 1.3]):
        x = torch.tensor([[theta]], dtype=D64, requires_grad=True)
        assert torch.autograd.gradcheck(follow, (x,), eps=GRADCHECK["eps"], atol=GRADCHECK["atol"], rtol=GRADCHECK["rtol"])


def planner(**kwargs) -> PosturePlanner:
    args = {"ie": arm(), "link": -1, "radii": [0.3], "margin": 0.0, "iters": 1, "restarts": 1, "waypoints": 2} | kwargs
    return PosturePlanner(**args)


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: PosturePath(L_PATH, 0.0), "speed"),
        (lambda: PosturePath(L_PATH, -1.0), "speed"),
        (lambda: PosturePath(L_PATH, 0.5, 0.0), "gain"),
        (lambda: PosturePath(L_PATH, 0.5, -2.0), "gain"),
        (lambda: PosturePath(L_PATH[0], 0.5), "waypoints"),  # one posture, rank 1
        (lambda: PosturePath(L_PATH[:1], 0.5), "waypoints"),  # one posture, (1, L)
        (lambda: PosturePath(L_PATH[None, :1], 0.5), "waypoints"),  # one posture, (B, 1, L)
        (lambda: PosturePath(L_PATH[None, None], 0.5), "waypoints"),  # rank 4
        (lambda: PosturePath(L_PATH, 0.5).set_path(L_PATH[:1]), "waypoints"),
        (lambda: planner(radii=[0.3, 0.0]), "radii"),
        (lambda: planner(radii=[-0.1]), "radii"),
        (lambda: planner(margin=-0.01), "margin"),
        (lambda: planner(link=3), "link"),
        (lambda: planner(link=-4), "link"),
        (lambda: planner(lower=[0.0, 0.0, 1.0], upper=[1.0, 1.0, 1.0]), "lower < upper"),
        (lambda: planner(lower=[0.0, 2.0, 0.0], upper=[1.0, 1.0, 1.0]), "lower < upper"),
        (lambda: planner(lower=[0.0, 0.0], upper=[1.0, 1.0]), "joint limits"),  # 2 limits for 3 links
        (lambda: planner(lower=[0.0, 0.0, 0.0]), "upper"),
        (lambda: planner(waypoints=0), "waypoints"),
        (lambda: planner(samples=0), "samples"),
        (lambda: planner(restarts=0), "restarts"),
        (lambda: planner(iters=0), "iters"),
        (lambda: planner(max_step=0.0), "max_step"),
    ],
)
def test_bad_arguments_are_rejected(build, match):
    with pytest.raises(ValueError, match=match):
        build()


@pytest.mark.parametrize(
    ("target", "obstacles", "match"),
    [
        ((3, 2), (2, 1, 2), "target"),  # a target too many
        ((2, 3), (2, 1, 2), "target"),  # 3-D targets
        ((2, 2), (2, 2), "obstacles"),  # obstacles without their count
        ((2, 2), (1, 1, 2), "obstacles"),  # obstacles for one element only
        ((2, 2), (2, 1, 3), "obstacles"),
        ((2, 2), (2, 2, 2), "radii"),  # two obstacles, one radius
    ],
)
def test_bad_scene_shapes_are_rejected(target, obstacles, match):
    start = torch.zeros(2, 3, dtype=D64)
    with pytest.raises(ValueError, match=match):
        planner()(start, torch.ones(target, dtype=D64), torch.ones(obstacles, dtype=D64))


def test_selection_prefers_a_path_without_contact_then_the_lowest_energy():
    """Per batch element: the lowest energy among contact-free restarts, else the lowest energy; one
    element's values never change another's choice (a NaN included)."""
    energy = torch.tensor([[1.0, 5.0, 2.0], [3.0, 4.0, 1.0], [0.5, float("nan"), 0.2]])  # (R = 3, B = 3)
    contact = torch.tensor([[True, False, True], [False, False, True], [True, True, True]])
    # element 0: only restart 1 is clear; 1: restarts 0 and 1 are clear, 1 is lower (its NaN has contact);
    # 2: every restart touches, so the lowest energy
    assert PosturePlanner.select(energy, contact).tolist() == [1, 1, 2]
