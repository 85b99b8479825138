"""The intrinsic-domain reaching intention (``pcaif.hierarchy.posture``), against analytic kinematics, and the
observation-started reset of an IE arm.

Oracles: the posture's reach error against ``tree_forward_kinematics`` (an independent forward kinematics);
the bent posture's closed form; reaching from the singular stretched posture, where the hand attractor's
pull has no component the joints can follow (``Jᵀ e = 0`` exactly).
"""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch
from common import EXACT, FLOAT32, GRADCHECK, assert_close

from pcaif.bodies import BodySettings, IEArmSettings, PostureSettings, build_ie_arm, start_at
from pcaif.hierarchy import PlanarIE, PostureReach, bent_posture, refined_posture, sampled_posture
from pcaif.kinematics import chain, tree_forward_kinematics
from pcaif.rollout import rollout


def test_bent_posture_bends_every_non_root_joint_by_a_polygon_angle():
    limits = torch.tensor([[-math.pi, math.pi]] * 4, dtype=torch.float64)
    posture = bent_posture(limits, torch.tensor([0.3] * 4), [-1, 0, 1, 2])
    assert_close(
        posture.double(),
        torch.tensor([0.3, 0.4 * math.pi, 0.4 * math.pi, 0.4 * math.pi], dtype=torch.float64),
        {"rtol": 1e-6, "atol": 1e-6},
    )
    # a limit that excludes the bend: clipped 0.1 inside it
    narrow = torch.tensor([[-math.pi, math.pi], [-0.5, 0.5]])
    assert bent_posture(narrow, torch.tensor([0.0, 0.0]), [-1, 0])[1] == pytest.approx(0.4)


def test_posture_reach_error_is_forward_kinematics_minus_target_over_the_reach():
    torch.manual_seed(0)
    lengths = [1.0, 0.7, 1.3]
    ie = PlanarIE(chain(lengths)).double()
    posture = torch.randn(5, 1, 1, 3, dtype=torch.float64)  # (B, Kv, E, L)
    targets = torch.randn(5, 1, 2, 2, dtype=torch.float64)  # (B, Kv, C, 2)
    beliefs = {"intrinsic": (None, posture), "extrinsic": (None, targets)}
    error = PostureReach(ie, links=[2, 1], causes=[0, 1])(beliefs)  # (B, 2, 2)
    lengths_t = ie.lengths.detach()  # the model's lengths (stored as float32 logs)
    ends = tree_forward_kinematics(posture[:, 0, 0], lengths_t, chain(lengths).ancestors.double())[1]
    expected = torch.stack(
        [(ends[:, 2] - targets[:, 0, 0]) / lengths_t.sum(), (ends[:, 1] - targets[:, 0, 1]) / lengths_t[:2].sum()], dim=1
    )
    assert_close(error, expected, EXACT)


def test_sampled_posture_starts_at_the_candidate_that_reaches():
    lengths = [1.0, 1.0]
    ie = PlanarIE(chain(lengths)).double()
    solution = torch.tensor([[0.4, 1.1]], dtype=torch.float64)
    target = tree_forward_kinematics(solution, torch.tensor(lengths, dtype=torch.float64), chain(lengths).ancestors.double())[1][
        :, -1
    ]
    limits = torch.tensor([[-math.pi, math.pi]] * 2, dtype=torch.float64)
    start = sampled_posture(ie, [1], target[:, None], limits, solution, 16, torch.Generator().manual_seed(0), refine=0)
    assert_close(start, solution, EXACT)


def _two_link_ik(target: torch.Tensor, l1: float, l2: float) -> torch.Tensor:
    """Both closed-form solutions ``(B, 2, 2)`` (elbow ``+``, ``−``) of a 2-link chain: ``cos q₂ = (r² − l₁² − l₂²) /
    (2 l₁ l₂)``, ``q₁ = atan2(y, x) − atan2(l₂ sin q₂, l₁ + l₂ cos q₂)``."""
    r2 = (target**2).sum(-1, keepdim=True)
    q2 = torch.acos((r2 - l1**2 - l2**2) / (2 * l1 * l2)) * torch.tensor([1.0, -1.0], dtype=target.dtype)  # (B, 2)
    q1 = torch.atan2(target[:, 1:], target[:, :1]) - torch.atan2(l2 * torch.sin(q2), l1 + l2 * torch.cos(q2))
    return torch.stack([q1, q2], dim=-1)


# the IK refinement converges quadratically: 20 steps from 0.3 rad off reach float64 rounding (measured ~1e-15)
IK_SOLVED = {"rtol": 0.0, "atol": 1e-9}


def test_refined_posture_converges_to_the_closed_form_inverse_kinematics():
    lengths = [1.0, 1.4]
    ie = PlanarIE(chain(lengths)).double()
    l1, l2 = ie.lengths.detach().tolist()
    generator = torch.Generator().manual_seed(3)
    radius = 0.6 + 1.6 * torch.rand(32, 1, generator=generator, dtype=torch.float64)  # inside the annulus [0.4, 2.4]
    heading = 2 * math.pi * torch.rand(32, 1, generator=generator, dtype=torch.float64)
    target = radius * torch.cat([torch.cos(heading), torch.sin(heading)], dim=1)  # (B, 2)
    solution = _two_link_ik(target, l1, l2)[:, 0]  # the elbow-positive branch
    start = solution + 0.3 * (2 * torch.rand(solution.shape, generator=generator, dtype=torch.float64) - 1)
    limits = torch.tensor([[-4 * math.pi, 4 * math.pi], [0.0, math.pi]], dtype=torch.float64)
    refined = refined_posture(ie, [1], target[:, None], limits, start, 20)
    assert_close(refined, solution, IK_SOLVED)


def test_refined_posture_stays_inside_the_limits_and_does_not_move_away_from_the_target():
    lengths = [1.0, 1.0]
    ie = PlanarIE(chain(lengths)).double()
    limits = torch.tensor([[-math.pi, math.pi], [0.0, 0.5]], dtype=torch.float64)  # the elbow cannot fold enough
    target = torch.tensor([[0.5, 0.5]], dtype=torch.float64)  # needs an elbow of about 2.4 rad
    start = torch.tensor([[0.0, 0.25]], dtype=torch.float64)
    ends = lambda q: tree_forward_kinematics(q, ie.lengths.detach(), chain(lengths).ancestors.double())[1][:, -1]  # noqa: E731
    refined = refined_posture(ie, [1], target[:, None], limits, start, 20)
    assert bool((refined >= limits[:, 0]).all() and (refined <= limits[:, 1]).all()), refined
    assert float((ends(refined) - target).norm()) <= float((ends(start) - target).norm())
    assert_close(refined[:, 1], torch.tensor([0.5], dtype=torch.float64), EXACT)  # pressed against the elbow's limit


def test_sampled_posture_is_the_nearest_posture_that_reaches():
    """Of the two exact solutions, the one nearer (in joint motion) to where the arm is, whatever sample was nearest."""
    lengths = [1.0, 1.2]
    ie = PlanarIE(chain(lengths)).double()
    l1, l2 = ie.lengths.detach().tolist()
    limits = torch.tensor([[-math.pi, math.pi]] * 2, dtype=torch.float64)
    target = torch.tensor([[0.3, 1.5], [-1.2, 0.4], [0.9, -0.9]], dtype=torch.float64)
    both = _two_link_ik(target, l1, l2)  # (B, 2, 2)
    both = torch.atan2(torch.sin(both), torch.cos(both))  # inside the limits (±π)
    for start in (torch.tensor([0.0, 0.0]), torch.tensor([1.0, 2.0]), torch.tensor([-1.0, -2.0])):
        start = start.double()
        motion = ((both - start) ** 2).mean(-1)  # (B, 2)
        nearest = both[torch.arange(3), motion.argmin(1)]
        found = sampled_posture(ie, [1], target[:, None], limits, start[None], 64, torch.Generator().manual_seed(0), start=start)
        assert_close(found, nearest, IK_SOLVED)


def _reach(targets, posture: bool, steps: int = 300) -> float:
    """Final hand–target distance over the reach, a 3-link chain started stretched along +x."""
    arm = IEArmSettings(
        body=BodySettings(lengths=[100.0, 100.0, 100.0], init_deg=[0.0, 0.0, 0.0]),
        targets=[{"name": "ball", "start": targets}],
        posture=PostureSettings(enabled=posture),
    )
    built = build_ie_arm(arm)
    rollout(built.agent, built.plant, steps, seed=0, progress=False)
    return float((built.plant.last_observation["hand"][0] - torch.tensor(targets)).norm()) / 300.0


@pytest.mark.parametrize("target", [[180.0, 0.0], [-150.0, 20.0]], ids=["on the stretched line", "behind the base"])
def test_reaching_through_the_potential_posture_leaves_the_singular_start(target):
    assert _reach(target, posture=True) < 0.05


def test_the_hand_attractor_stalls_at_the_singular_start():
    # the straight pull toward a target on the stretched arm's own line has no component along any joint's motion
    assert _reach([180.0, 0.0], posture=False, steps=150) > 0.3


def test_start_at_puts_the_beliefs_at_the_observed_posture_with_a_consistent_chain():
    arm = IEArmSettings(
        body=BodySettings(lengths=[100.0, 80.0], init_deg=[20.0, 30.0]), targets=[{"name": "ball", "start": [90.0, 60.0]}]
    )
    agent = build_ie_arm(arm, batch_size=3).agent
    angles = torch.tensor([[0.1, 0.2], [0.3, -0.4], [1.0, 0.5]])
    start_at(agent, angles)
    assert_close(agent.units["intrinsic"].mu_x[:, 0, 0], angles, EXACT)
    link = agent.units["extrinsic"].prior_x.link
    prediction = link.ie(agent.units["intrinsic"].mu_x[:, 0], agent.units["extrinsic"].mu_x[:, 0])
    assert_close(prediction, agent.units["extrinsic"].mu_x[:, 0], {"rtol": 1e-5, "atol": 1e-5})  # float32 chain


@pytest.mark.parametrize(
    "angles, message",
    [(torch.zeros(2, 2), "shape"), (torch.zeros(3, 3), "shape"), (torch.full((3, 2), math.nan), "NaN")],
    ids=["wrong batch", "wrong joints", "NaN"],
)
def test_start_at_rejects_bad_angles_before_any_change(angles, message):
    arm = IEArmSettings(body=BodySettings(lengths=[100.0, 80.0], init_deg=[20.0, 30.0]))
    agent = build_ie_arm(arm, batch_size=3).agent
    before = agent.units["intrinsic"].mu_x.clone()
    with pytest.raises(ValueError, match=message):
        start_at(agent, angles)
    assert torch.equal(agent.units["intrinsic"].mu_x, before)


def test_set_beliefs_names_the_unit_and_the_shape():
    agent = build_ie_arm(IEArmSettings(body=BodySettings(lengths=[100.0, 80.0], init_deg=[20.0, 30.0]))).agent
    with pytest.raises(ValueError, match="unknown unit 'hand'"):
        agent.set_beliefs({"hand": (torch.zeros(1), None)})
    with pytest.raises(ValueError, match=r"unit 'intrinsic' mu_x has shape \(1, 2\)"):
        agent.set_beliefs({"intrinsic": (torch.zeros(1, 2), None)})


def test_posture_attractor_caps_speed_and_braking_in_closed_form():
    from pcaif.hierarchy import PostureAttractor

    x = torch.zeros(1, 1, 3, dtype=torch.float64)
    target = torch.tensor([[[[2.0, -0.5, 0.01]]]], dtype=torch.float64)  # (B, Kv, E, L)
    f = PostureAttractor(gain=1.0, max_speed=0.4, max_accel=torch.tensor([0.02, 1.0, 1.0], dtype=torch.float64)).double()(
        x, target
    )
    scaled = torch.tensor([2.0, -0.5, 0.01], dtype=torch.float64) * (0.4 / 2.0)  # the ∞-norm cap: a straight line
    braking = torch.tensor([math.sqrt(2 * 0.02 * 2.0), -0.1, 0.002], dtype=torch.float64)  # √(2 α |Δ|) where it binds
    expected = torch.where(scaled.abs() > braking.abs(), braking, scaled)
    assert_close(f[0, 0], expected, EXACT)


def test_torque_joints_are_capped_by_their_actuator_not_by_max_speed():
    """A torque arm's intention (``_posture_dynamics``) asks for ``min(kΔ, √(2 α Δ))`` with ``α = braking g limit
    / I``, whatever ``max_speed``; a velocity arm's for ``kΔ`` capped at ``max_speed`` (closed forms)."""
    from pcaif.bodies import ActuatorSettings
    from pcaif.bodies.ie_arm import _posture_dynamics

    posture = PostureSettings(enabled=True, gain=0.5, max_speed=0.3, braking=0.2)
    delta = torch.tensor([2.0, 0.4], dtype=torch.float64)
    x = torch.zeros(1, 1, 2, dtype=torch.float64)
    cause = delta.view(1, 1, 1, 2)  # (B, Kv, E, L)
    torque = ActuatorSettings(kind="torque", inertia=[2.0, 0.5], gear=[1.0, 1.0], limit=0.8)
    arm = IEArmSettings(body=BodySettings(lengths=[1.0, 1.0], init_deg=[0.0, 0.0]), posture=posture, actuator=torque)
    field = _posture_dynamics(arm, 2).field.double()
    alpha = 0.2 * 1.0 * 0.8 / torch.tensor([2.0, 0.5], dtype=torch.float64)
    expected = torch.minimum(0.5 * delta, torch.sqrt(2 * alpha * delta))  # [√0.32, 0.2]: above 0.3, not capped there
    assert_close(field(x, cause)[0, 0], expected, FLOAT32)  # α is built in the default dtype (float32)
    velocity = dataclasses.replace(arm, actuator=ActuatorSettings())
    field = _posture_dynamics(velocity, 2).double()
    assert_close(field(x, cause)[0, 0], 0.5 * delta * (0.3 / 1.0), EXACT)  # the ∞-norm cap at 0.3: a straight line


def test_track_velocity_accelerates_a_joint_held_short_of_the_posture():
    """``θ'' = λ (f(θ, θ*) − θ')``; the first-order field alone predicts ``∂f/∂θ · θ' = −k θ'``: deceleration."""
    from pcaif import Precision, Unit
    from pcaif.hierarchy import PostureAttractor, TrackVelocity

    k, lam = 0.5, 1.2
    field = PostureAttractor(gain=k)
    posture = torch.tensor([[[[1.0, -0.4]]]], dtype=torch.float64)  # θ* (B, Kv, E, L)
    path = torch.tensor([[[[0.2, 0.1]], [[0.3, 0.0]], [[0.0, 0.0]]]], dtype=torch.float64)  # θ, θ' (believed moving), θ''
    accel = TrackVelocity(field, lam)(path[:, :2], posture)
    assert_close(accel, lam * (k * (posture[:, 0] - path[:, 0]) - path[:, 1]), EXACT)
    assert float(accel[0, 0, 0]) > 0  # at rest short of θ*: accelerated toward it

    def unit(dynamics):
        return Unit("u", (1, 2), orders=3, dynamics=dynamics, dynamics_precision=Precision(1.0), cause_shape=(1, 2))

    first = unit(field).energy_terms(path, posture, {}, {})["dynamics"]
    second = unit(TrackVelocity(field, lam)).energy_terms(path, posture, {}, {})["dynamics"]
    e_first = torch.cat([path[:, 1] - k * (posture[:, 0] - path[:, 0]), path[:, 2] + k * path[:, 1]], dim=1)  # θ', θ''
    assert_close(first, 0.5 * (e_first**2).sum((1, 2)), EXACT)
    assert_close(second, 0.5 * ((path[:, 2] - accel) ** 2).sum((1, 2)), EXACT)
    with pytest.raises(ValueError, match="rate must be finite and > 0"):
        TrackVelocity(field, 0.0)


def test_posture_reach_in_motion_is_the_link_velocity_minus_the_targets_over_the_reach():
    """Orders 2: ``(J θ*' − v') / R`` against central differences of the independent forward kinematics."""
    g = torch.Generator().manual_seed(5)
    lengths = [1.0, 0.7, 1.3]
    ie = PlanarIE(chain(lengths)).double()
    posture = torch.randn(4, 2, 1, 3, generator=g, dtype=torch.float64)  # [θ*, θ*']
    targets = torch.randn(4, 2, 1, 2, generator=g, dtype=torch.float64)  # [v, v']
    error = PostureReach(ie, links=[2], causes=[0], orders=2)({"intrinsic": (None, posture), "extrinsic": (None, targets)})
    lengths_t, ancestors = ie.lengths.detach(), chain(lengths).ancestors.double()

    def hand(angles):
        return tree_forward_kinematics(angles, lengths_t, ancestors)[1][:, 2]

    h = GRADCHECK["eps"]
    velocity = (hand(posture[:, 0, 0] + h * posture[:, 1, 0]) - hand(posture[:, 0, 0] - h * posture[:, 1, 0])) / (2 * h)
    reach = lengths_t.sum()
    assert_close(error[:, 0, 0], (hand(posture[:, 0, 0]) - targets[:, 0, 0]) / reach, EXACT)
    assert_close(error[:, 1, 0], (velocity - targets[:, 1, 0]) / reach, GRADCHECK)  # finite differences
    with pytest.raises(ValueError, match="orders 2 needs two cause orders"):
        PostureReach(ie, links=[2], causes=[0], orders=2)({"intrinsic": (None, posture[:, :1]), "extrinsic": (None, targets)})


def test_posture_attractor_feeds_the_postures_velocity_forward():
    from pcaif.hierarchy import PostureAttractor

    x = torch.tensor([[[0.0, 1.0]]], dtype=torch.float64)
    path = torch.tensor([[[[0.5, 1.0]], [[0.2, -0.1]]]], dtype=torch.float64)  # [θ*, θ*'] (B, 2, E, L)
    f = PostureAttractor(gain=0.4)(x, path)
    assert_close(f, 0.4 * (path[:, 0] - x) + path[:, 1], EXACT)
