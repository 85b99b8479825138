"""The grasp rule of :class:`~pcaif.plants.GraspWorld` against closed-form scripted scenes.

A 2-link arm (lengths 1, 1) with two one-joint fingers on its second link: the hand point is the end of link 1,
``(cos θ₀ + cos(θ₀ + θ₁), sin θ₀ + sin(θ₀ + θ₁))``; the fingers open at ±30°, closed at ∓10°, so commanding
``(closed − open) / 4`` for four unit steps closes the grip (closure 0.25 a step, past 0.8 at the fourth).
"""

from __future__ import annotations

import math

import pytest
import torch

from pcaif import ArmWorld, ObjectSpec
from pcaif.plants import GraspWorld
from tests.common import FLOAT32, assert_close

pytestmark = pytest.mark.usefixtures("float64_default")

OPEN, CLOSED = [30.0, -30.0], [-10.0, 10.0]
CLOSE = [math.radians(c - o) / 4 for o, c in zip(OPEN, CLOSED, strict=True)]  #: finger speeds that close in 4 steps
RADIUS = 0.3


def world(ball_start, ball_velocity=(0.0, 0.0), batch_size=1, **grasp):
    ball = ObjectSpec("ball", "ball", "linear", list(ball_start), list(ball_velocity))
    arm = ArmWorld([1.0, 1.0, 0.3, 0.3], [0.0, 0.0, *OPEN], dt=1.0, objects=[ball], parents=[-1, 0, 1, 1], batch_size=batch_size)
    return GraspWorld(arm, hand_link=1, grip_joints=[2, 3], open_deg=OPEN, closed_deg=CLOSED, radius=RADIUS, **grasp)


def command(arm=(0.0, 0.0), fingers=(0.0, 0.0)) -> torch.Tensor:
    return torch.tensor([[*arm, *fingers]])


def hand(theta0: float, theta1: float = 0.0) -> torch.Tensor:
    return torch.tensor([[math.cos(theta0) + math.cos(theta0 + theta1), math.sin(theta0) + math.sin(theta0 + theta1)]])


def test_closing_on_the_ball_grasps_it_carries_it_with_the_hand_and_opening_leaves_it_at_rest():
    plant = world([2.2, 0.0])
    obs = plant.reset(0)
    assert obs["held_ball"].item() == 0 and obs["grip"].item() == 0.0
    held = []
    for k in range(4):
        obs, info = plant.step(command(fingers=CLOSE))
        held.append(info["held_ball"].item())
        assert_close(info["grip"], torch.tensor([[0.25 * (k + 1)]]), FLOAT32)
    assert held == [0, 0, 0, 1]  # grasped at the step the closure passes 0.8
    assert_close(info["ball"], hand(0.0), FLOAT32)  # and pulled into the hand
    for k in range(1, 6):  # the shoulder turns 0.1 rad a step: the ball goes round with the hand
        obs, info = plant.step(command(arm=(0.1, 0.0)))
        assert_close(info["ball"], hand(0.1 * k), FLOAT32)
        assert_close(info["grasp"], hand(0.1 * k), FLOAT32)
        assert_close(obs["ball"], info["ball"], FLOAT32)
    obs, info = plant.step(command(arm=(0.1, 0.0), fingers=[-c for c in CLOSE]))  # closure back to 0.75: released
    assert info["held_ball"].item() == 0 and info["resting_ball"].item() == 1
    released_at = hand(0.6)  # the hand moved with the ball in it, then the grip opened
    assert_close(info["ball"], released_at, FLOAT32)
    for _ in range(3):
        _, info = plant.step(command(arm=(-0.2, 0.3)))
        assert_close(info["ball"], released_at, FLOAT32)  # at rest where it was let go
    assert info["resting_ball"].item() == 1


def test_a_closed_hand_that_arrives_at_the_ball_does_not_grasp_it():
    plant = world([2.6, 0.0], [-0.1, 0.0])  # the ball rolls into the hand: within 0.3 from step 3 on
    plant.reset(0)
    for _ in range(4):
        plant.step(command(fingers=CLOSE))  # closed at step 4, while the ball is 0.2 away: grasped
    assert plant.last_observation["held_ball"].item() == 1
    plant = world([3.0, 0.0], [-0.1, 0.0])  # now it arrives after the grip closed (step 4: 0.6 away)
    plant.reset(0)
    within = []
    for _ in range(12):
        _, info = plant.step(command(fingers=CLOSE) if plant.closure.item() < 0.8 else None)
        within.append((info["ball"] - hand(0.0)).norm().item() <= RADIUS)
        assert info["held_ball"].item() == 0
    assert any(within)  # it passed through the hand
    assert_close(info["ball"], torch.tensor([[1.8, 0.0]]), FLOAT32)  # and rolled on at its own speed


def test_closing_with_the_ball_out_of_reach_of_the_hand_grasps_nothing():
    plant = world([2.0, RADIUS + 0.01])
    plant.reset(0)
    for _ in range(4):
        _, info = plant.step(command(fingers=CLOSE))
    assert info["held_ball"].item() == 0 and info["resting_ball"].item() == 0


def test_batch_elements_grasp_independently_and_reset_clears():
    ball = ObjectSpec("ball", "ball", "linear", [[2.2, 0.0], [2.0, 0.5]], [0.0, 0.0])
    arm = ArmWorld([1.0, 1.0, 0.3, 0.3], [0.0, 0.0, *OPEN], dt=1.0, objects=[ball], parents=[-1, 0, 1, 1], batch_size=2)
    plant = GraspWorld(arm, hand_link=1, grip_joints=[2, 3], open_deg=OPEN, closed_deg=CLOSED, radius=RADIUS)
    plant.reset(0)
    for _ in range(4):
        _, info = plant.step(command(fingers=CLOSE).expand(2, 4))
    assert info["held_ball"][:, 0].tolist() == [1.0, 0.0]
    obs = plant.reset(0)
    assert obs["held_ball"].sum().item() == 0 and not plant.held.any() and not plant.resting.any()


def test_a_checkpoint_resumes_the_grasp_exactly():
    plant = world([2.2, 0.0])
    plant.reset(0)
    for _ in range(4):
        plant.step(command(fingers=CLOSE))
    state = plant.state_dict()
    later = [plant.step(command(arm=(0.1, 0.0)))[1]["ball"] for _ in range(3)]
    other = world([0.0, 0.0])
    other.reset(0)
    other.load_state_dict(state)
    again = [other.step(command(arm=(0.1, 0.0)))[1]["ball"] for _ in range(3)]
    for a, b in zip(later, again, strict=True):
        assert torch.equal(a, b)


def test_bad_settings_are_named():
    arm = ArmWorld([1.0, 1.0, 0.3, 0.3], [0.0, 0.0, *OPEN], objects=[ObjectSpec("ball")], parents=[-1, 0, 1, 1])
    base = {"hand_link": 1, "grip_joints": [2, 3], "open_deg": OPEN, "closed_deg": CLOSED, "radius": RADIUS}
    cases = [
        ({"grip_joints": [2, 7]}, "must be joints of this 4-joint arm"),
        ({"open_deg": [30.0]}, "one angle per grip joint"),
        ({"closed_deg": OPEN}, "different open and closed angles"),
        ({"radius": 0.0}, "radius must be > 0"),
        ({"closed_at": 1.5}, "closed_at in \\(0, 1\\]"),
        ({"objects": ["cube"]}, "unknown objects \\['cube'\\]"),
    ]
    for change, match in cases:
        with pytest.raises(ValueError, match=match):
            GraspWorld(arm, **(base | change))
