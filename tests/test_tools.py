"""Tools as virtual levels (:mod:`pcaif.hierarchy.tools`) and the stick of :class:`~pcaif.plants.ToolWorld`.

Oracles: the closed-form planar kinematics of a held stick, finite differences of the virtual link's motion, a
length inferred from noiseless views, and scripted plant scenes whose grasp step and carried stick are computed by
hand.
"""

from __future__ import annotations

import math

import pytest
import torch

from pcaif import Agent, ArmWorld, Likelihood, ObjectSpec, Precision
from pcaif.hierarchy import PlanarIE, ie_units
from pcaif.hierarchy.tools import LENGTH, Follow, OrientationNorm, VirtualLink, rototranslate, virtual_units
from pcaif.kinematics import chain
from pcaif.plants.tool import ToolWorld
from tests.common import EXACT, FLOAT32, assert_close

pytestmark = pytest.mark.usefixtures("float64_default")


def held_stick_tip(hand: torch.Tensor, phi: torch.Tensor, angle: torch.Tensor, length: torch.Tensor) -> torch.Tensor:
    """The far end of a stick held at ``angle`` to a hand at ``hand`` ``(…, 2)`` with orientation ``phi``."""
    return hand + length.unsqueeze(-1) * torch.stack([torch.cos(phi + angle), torch.sin(phi + angle)], -1)


def test_rototranslate_is_the_held_sticks_closed_form():
    gen = torch.Generator().manual_seed(0)
    phi, angle = torch.rand(5, generator=gen) * 6 - 3, torch.rand(5, generator=gen) * 6 - 3
    hand, length = torch.randn(5, 2, generator=gen), torch.rand(5, generator=gen) + 0.5
    frame = torch.cat([hand, torch.stack([phi.cos(), phi.sin()], -1)], -1)
    out = rototranslate(angle, length, frame)
    assert_close(out[:, :2], held_stick_tip(hand, phi, angle, length))
    assert_close(out[:, 2:], torch.stack([torch.cos(phi + angle), torch.sin(phi + angle)], -1))


def body_frames(angles: torch.Tensor) -> torch.Tensor:
    """Frames ``(B, E, L, 4)`` of a 2-link chain (1, 0.8) at ``angles (B, E, 2)``."""
    return PlanarIE(chain([1.0, 0.8])).chain_from_angles(angles)


def test_virtual_link_predicts_each_pathways_tip_and_its_motion():
    """Order 0: ``T(θ, l)ᵀ`` of the chosen entities' hand frames; order 1: the time derivative, by finite differences
    of the prediction along the beliefs' motion."""
    gen = torch.Generator().manual_seed(1)
    angles, tool = torch.randn(2, 3, 2, generator=gen), torch.rand(2, 2, 2, generator=gen) + 0.5
    link = VirtualLink("body", "tool_i", "tool_e", parent=1, entities=[2, 0], orders=2)
    frames = body_frames(angles)  # (B, 3, 2, 4)
    motion_f, motion_t = torch.randn(frames.shape, generator=gen), torch.randn(tool.shape, generator=gen)
    beliefs = {"body": (torch.stack([frames, motion_f], 1), None), "tool_i": (torch.stack([tool, motion_t], 1), None)}
    out = link(beliefs)  # (B, 2, E_v, 4)
    phi = angles.sum(-1)  # (B, 3): the hand's orientation
    for k, entity in enumerate([2, 0]):
        tip = held_stick_tip(frames[:, entity, 1, :2], phi[:, entity], tool[:, k, 0], tool[:, k, LENGTH])
        assert_close(out[:, 0, k, :2], tip)
    h = 1e-6
    ahead = link.predict(tool + h * motion_t, frames + h * motion_f)
    behind = link.predict(tool - h * motion_t, frames - h * motion_f)
    assert_close(out[:, 1], (ahead - behind) / (2 * h), {"rtol": 1e-7, "atol": 1e-7})


def test_virtual_units_start_at_the_prediction_and_refuse_bad_initial_tools():
    link = VirtualLink("extrinsic", "tool_i", "tool_e", parent=1, entities=[0])
    angles = torch.tensor([[0.3, -0.2]])
    unit_i, unit_e = virtual_units(link, torch.tensor([[0.5, 1.2]]), body_frames(angles[None])[0], Precision(1.0))
    assert unit_i.state_shape == (1, 2) and unit_e.state_shape == (1, 4)
    tip = held_stick_tip(body_frames(angles[None])[0, 0, 1, :2], angles.sum(), torch.tensor(0.5), torch.tensor(1.2))
    assert_close(unit_e.mu_x[0, 0, 0, :2], tip)
    with pytest.raises(ValueError, match=r"init_tool must be \(1, 2\)"):
        virtual_units(link, torch.zeros(2, 2), body_frames(angles[None])[0], Precision(1.0))
    with pytest.raises(ValueError, match="lengths must be > 0"):
        virtual_units(link, torch.tensor([[0.0, -1.0]]), body_frames(angles[None])[0], Precision(1.0))
    with pytest.raises(ValueError, match="orders must be 1 or 2"):
        VirtualLink("a", "b", "c", parent=0, entities=[0], orders=3)


def test_follow_pulls_the_targets_toward_the_detached_sources_only():
    follow = Follow((1, slice(None)), (0, slice(None)), gain=0.5)
    x = torch.tensor([[[1.0, 2.0], [3.0, -1.0]]], requires_grad=True)
    f = follow(x)
    assert_close(f.detach(), torch.tensor([[[0.0, 0.0], [-1.0, 1.5]]]), EXACT)
    (grad,) = torch.autograd.grad(f.sum(), x)
    assert_close(grad, torch.tensor([[[0.0, 0.0], [-0.5, -0.5]]]), EXACT)  # no gradient reaches the source
    with pytest.raises(ValueError, match="select different shapes"):
        Follow((1, 0), (0, slice(None)), gain=1.0)(x)
    with pytest.raises(ValueError, match="gain must be > 0"):
        Follow(0, 1, gain=0.0)


def test_orientation_norm_is_zero_on_unit_orientations():
    frames = torch.tensor([[[[0.0, 0.0, 0.6, 0.8], [1.0, 1.0, 1.2, 1.6]], [[0.0, 0.0, 0.0, 2.0], [0.0, 0.0, 1.0, 0.0]]]])
    c = OrientationNorm("e", entities=[1])({"e": (frames.unsqueeze(1), None)})
    assert_close(c, torch.tensor([[[1.0, 0.0]]]), EXACT)
    assert_close(OrientationNorm("e")({"e": (frames.unsqueeze(1), None)})[0, 0], torch.tensor([0.0, 1.0]), EXACT)


def held_stick_agent(angles: torch.Tensor, init_length: float, orders: int = 2) -> Agent:
    """A 2-link arm seen by proprioception and vision, and the virtual level of a stick it holds: the stick's far end
    seen at the virtual level; its angle and length start at 0 and ``init_length``."""
    batch = angles.shape[0]
    ie = PlanarIE(chain([1.0, 0.8]))
    proprio = Likelihood(lambda x, v: x[:, 0], Precision(1.0), linear=True)  # the one entity's angles
    vision = Likelihood(lambda x, v: x[:, 0, :, :2], Precision(1.0), linear=True)
    units = ie_units(
        ie,
        torch.zeros(1, 2),
        Precision(1.0),
        link_orders=orders,
        intrinsic={"likelihoods": {"proprio": proprio}},
        extrinsic={"likelihoods": {"vision": vision}},
        batch_size=batch,
    )
    link = VirtualLink("extrinsic", "tool_i", "tool_e", parent=1, entities=[0], orders=orders)
    tip = Likelihood(lambda x, v: x[:, 0, :2], Precision(1.0), linear=True)
    tool = virtual_units(
        link,
        torch.tensor([[0.0, init_length]]),
        ie.chain_from_angles(torch.zeros(1, 2)),
        Precision(1.0),
        extrinsic={"likelihoods": {"tip": tip}},
        batch_size=batch,
    )
    return Agent([*units, *tool], dt=0.1)


def test_a_tool_of_known_length_is_inferred_from_noiseless_views_to_one_percent():
    """Eight seeded scenes: a 2-link arm (1, 0.8) at random angles holds a stick of length 1.6 at a random angle; the
    agent sees its joint angles, its link ends and the stick's far end, and starts believing a stick of 0.96 (the
    ``tool_use`` task's 120 for 200) held straight. After 600 steps of inference (dt 0.1) every length is within 1 %
    (0.1 % measured; 0.7 % after 400)."""
    gen = torch.Generator().manual_seed(0)
    angles = (torch.rand(8, 2, generator=gen) * 2 - 1) * math.pi / 2
    held_at = (torch.rand(8, generator=gen) * 2 - 1) * math.pi / 2
    length = 1.6
    frames = PlanarIE(chain([1.0, 0.8])).chain_from_angles(angles)  # (8, 2, 4)
    tip = held_stick_tip(frames[:, 1, :2], angles.sum(-1), held_at, torch.full((8,), length))
    agent = held_stick_agent(angles, init_length=0.6 * length)
    inputs = {
        "intrinsic": {"proprio": angles.view(8, 1, 2)},
        "extrinsic": {"vision": frames[:, None, :, :2]},
        "tool_e": {"tip": tip.view(8, 1, 2)},
    }
    for _ in range(600):
        agent.step(inputs=inputs)
    tool = agent.units["tool_i"].mu_x[:, 0, 0]  # (8, 2)
    relative = (tool[:, LENGTH] - length).abs() / length
    assert bool((relative < 0.01).all()), relative
    angle_error = torch.atan2(torch.sin(tool[:, 0] - held_at), torch.cos(tool[:, 0] - held_at)).abs()
    assert bool((angle_error < 0.01).all()), angle_error


# ---------------------------------------------------------------------- the plant
STICK_LENGTH, RADIUS = 1.0, 0.12


def stick_world(start=(2.5, 0.0), velocity=(-0.05, 0.0), heading_deg=90.0, bounds=None, batch_size=1) -> ToolWorld:
    """A 2-link arm (1, 1) from (0, 0), its hand at (2, 0) facing 0; a stick of length 1 whose near end drifts."""
    stick = ObjectSpec("stick", "square", "linear", list(start), list(velocity), bounds=bounds)
    arm = ArmWorld([1.0, 1.0], [0.0, 0.0], dt=1.0, objects=[stick], batch_size=batch_size)
    return ToolWorld(arm, name="stick", length=STICK_LENGTH, heading_deg=heading_deg, radius=RADIUS)


def test_a_free_stick_drifts_without_turning_and_is_grasped_when_its_near_end_reaches_the_hand():
    """The near end starts 0.5 from the hand and drifts 0.05 a step toward it: after step ``t`` it is ``0.5 − 0.05 t``
    away, within the radius 0.12 first at ``t = 8``; until then the tip is the near end plus ``(0, 1)`` (heading 90°)."""
    plant = stick_world()
    obs = plant.reset(0)
    assert obs["held_stick"].item() == 0
    for t in range(1, 9):
        obs, info = plant.step(torch.zeros(1, 2))
        near = torch.tensor([[2.5 - 0.05 * t, 0.0]])
        if t < 8:
            assert info["held_stick"].item() == 0, t
            assert_close(info["stick"], near, FLOAT32)
            assert_close(info["stick_tip"], near + torch.tensor([[0.0, STICK_LENGTH]]), FLOAT32)
    assert info["held_stick"].item() == 1
    hand = torch.tensor([[2.0, 0.0]])
    assert_close(info["stick"], hand, FLOAT32)  # the near end is pulled into the hand at the grasp
    assert_close(info["stick_tip"], hand + torch.tensor([[0.0, STICK_LENGTH]]), FLOAT32)
    assert_close(obs["stick_tip"], info["stick_tip"], FLOAT32)
    assert_close(plant.offset, torch.tensor([math.pi / 2]), FLOAT32)  # held at 90° to the hand


def test_a_held_stick_moves_rigidly_with_the_hand():
    """Once held at δ = 90°, with the shoulder turning 0.1 and the elbow −0.05 a step, the near end is the hand
    ``(cos a + cos(a + b), sin a + sin(a + b))`` and the tip ``hand + (cos(a + b + δ), sin(a + b + δ))``."""
    plant = stick_world(start=(2.05, 0.0), velocity=(0.0, 0.0))
    plant.reset(0)
    obs, info = plant.step(torch.zeros(1, 2))
    assert info["held_stick"].item() == 1
    for k in range(1, 11):
        obs, info = plant.step(torch.tensor([[0.1, -0.05]]))
        a, b = 0.1 * k, -0.05 * k
        hand = torch.tensor([[math.cos(a) + math.cos(a + b), math.sin(a) + math.sin(a + b)]])
        phi = torch.tensor([a + b])
        assert_close(info["stick"], hand, FLOAT32)
        assert_close(info["stick_tip"], held_stick_tip(hand, phi, torch.tensor(math.pi / 2), torch.tensor([1.0])), FLOAT32)
        assert_close(info["stick_heading"], (phi + math.pi / 2).unsqueeze(-1), FLOAT32)
        assert info["held_stick"].item() == 1


def test_the_grasp_is_per_scene_and_a_stick_out_of_reach_bounces_in_its_box():
    """Two scenes: the first as above (grasped at step 8), the second drifting away and bouncing off ``x = 2.7``."""
    plant = stick_world(
        start=[[2.5, 0.0], [2.5, 0.0]], velocity=[[-0.05, 0.0], [0.05, 0.0]], bounds=[0.0, -1.0, 2.7, 1.0], batch_size=2
    )
    plant.reset(0)
    for _ in range(8):
        _, info = plant.step(torch.zeros(2, 2))
    assert info["held_stick"][:, 0].tolist() == [1.0, 0.0]
    assert_close(info["stick"][1], torch.tensor([2.7 - (0.4 - 0.2), 0.0]), FLOAT32)  # 2.5 + 0.4, folded at 2.7
    assert_close(plant.heading[1], torch.tensor(math.pi / 2), FLOAT32)


def test_the_plant_resumes_from_its_state_dict():
    plant = stick_world()
    plant.reset(0)
    for _ in range(9):
        plant.step(torch.tensor([[0.02, 0.0]]))
    state = plant.state_dict()
    after = [plant.step(torch.tensor([[0.03, -0.01]]))[1]["stick_tip"] for _ in range(3)]
    other = stick_world()
    other.reset(1)
    other.load_state_dict(state)
    again = [other.step(torch.tensor([[0.03, -0.01]]))[1]["stick_tip"] for _ in range(3)]
    for a, b in zip(after, again, strict=True):
        assert_close(a, b, EXACT)


def test_tool_world_refuses_bad_arguments():
    arm = ArmWorld([1.0, 1.0], [0.0, 0.0], objects=[ObjectSpec("stick")])
    with pytest.raises(ValueError, match="unknown object 'ball'"):
        ToolWorld(arm, name="ball", length=1.0, heading_deg=0.0, radius=0.1)
    with pytest.raises(ValueError, match="must be > 0"):
        ToolWorld(arm, name="stick", length=0.0, heading_deg=0.0, radius=0.1)
    with pytest.raises(ValueError, match="hand_link 5"):
        ToolWorld(arm, name="stick", length=1.0, heading_deg=0.0, radius=0.1, hand_link=5)
