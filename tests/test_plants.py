"""Plants and sensors against analytic oracles: forward kinematics, object motion, embeddings."""

from __future__ import annotations

import math

import torch

from pcaif import ArmWorld, ObjectSpec, Sensor, planar_forward_kinematics
from pcaif.plants import PlantWrapper
from tests.common import EXACT, FLOAT32, assert_close


def test_forward_kinematics_matches_trigonometry():
    g = torch.Generator().manual_seed(0)
    angles = torch.rand(5, 3, generator=g, dtype=torch.float64) * 2 - 1
    lengths = torch.tensor([3.0, 2.0, 1.0], dtype=torch.float64)
    joints = planar_forward_kinematics(angles, lengths)
    a1, a2, a3 = angles.unbind(-1)
    hand_x = 3 * torch.cos(a1) + 2 * torch.cos(a1 + a2) + torch.cos(a1 + a2 + a3)
    hand_y = 3 * torch.sin(a1) + 2 * torch.sin(a1 + a2) + torch.sin(a1 + a2 + a3)
    assert joints.shape == (5, 4, 2)
    assert_close(joints[:, 0], torch.zeros(5, 2, dtype=torch.float64), EXACT)
    assert_close(joints[:, 1], 3 * torch.stack([torch.cos(a1), torch.sin(a1)], -1), EXACT)
    assert_close(joints[:, -1], torch.stack([hand_x, hand_y], -1), EXACT)


def test_velocity_control_and_joint_limits():
    plant = ArmWorld([1.0, 1.0], [0.0, 0.0], limits_deg=[[-10, 10], [-90, 90]], dt=0.5)
    plant.reset(0)
    obs, _ = plant.step(torch.tensor([[1.0, 1.0]]))
    assert_close(obs["joint_angles"], torch.tensor([[math.radians(10), 0.5]]), FLOAT32)  # joint 1 clipped
    assert_close(obs["joint_velocities"], torch.tensor([[math.radians(10) / 0.5, 1.0]]), FLOAT32)


def test_objects_move_bounce_rotate_and_touch():
    specs = [
        ObjectSpec("ball", motion="linear", start=[0.0, 0.0], velocity=[2.0, 0.0], bounds=[-5.0, -5.0, 5.0, 5.0]),
        ObjectSpec("target", motion="rotating", radius=2.0, phase_deg=90.0, angular_speed_deg=90.0),
    ]
    plant = ArmWorld([1.0], [0.0], objects=specs, touch_radius=0.5)
    plant.reset(0)
    xs = [plant.step(None)[1]["ball"][0, 0].item() for _ in range(4)]
    assert xs == [2.0, 4.0, 4.0, 2.0]  # 6 reflects at 5 to 4, then moves back
    info = plant.step(None)[1]
    # phase 90 + 5 * 90 = 540 deg: the target sits at angle 180 deg, radius 2
    assert_close(info["target"], torch.tensor([[-2.0, 0.0]]), FLOAT32)
    assert_close(info["target_angle"], torch.tensor([[math.radians(540)]]), FLOAT32)
    plant.objects.position[:, 0] = torch.tensor([1.2, 0.0])
    assert plant.observe()[1]["touch_ball"].item() == 1.0


def test_noise_is_seeded_and_private():
    plant = ArmWorld([1.0], [0.0], noise={"joint_angles": 0.1})
    torch.manual_seed(123)
    a = plant.reset(7)["joint_angles"]
    torch.manual_seed(999)
    b = plant.reset(7)["joint_angles"]
    assert torch.equal(a, b) and a.abs().item() > 0


def test_sensor_embeds_finite_differences():
    sensor = Sensor("o", "u", "m", orders=3, dt=0.5)
    values = [torch.tensor([[t**2]], dtype=torch.float64) for t in (0.0, 1.0, 2.0, 3.0)]
    outs = []
    for v in values:
        out, history = sensor.read({"o": v})
        sensor.commit(history)
        outs.append(out)
    # samples of t² every 0.5 time units: first difference (9 - 4) / 0.5, second (9 - 2*4 + 1) / 0.25
    assert_close(outs[-1][0, :, 0], torch.tensor([9.0, 10.0, 8.0], dtype=torch.float64), EXACT)
    assert_close(outs[0][0, :, 0], torch.tensor([0.0, 0.0, 0.0], dtype=torch.float64), EXACT)
    assert_close(outs[1][0, :, 0], torch.tensor([1.0, 2.0, 0.0], dtype=torch.float64), EXACT)


def test_objects_can_differ_per_batch_element():
    """One start, velocity and bounce box per batch element: B scenes in one plant."""
    starts = [[10.0, 0.0], [0.0, 20.0], [-5.0, -5.0]]
    velocity = [[1.0, 0.0], [0.0, -2.0], [0.5, 0.5]]
    bounds = [[-100.0, -100.0, 10.5, 100.0], [-100.0, 19.0, 100.0, 100.0], [-100.0, -100.0, 100.0, 100.0]]
    world = ArmWorld(
        [1.0], [0.0], objects=[ObjectSpec("t", motion="linear", start=starts, velocity=velocity, bounds=bounds)], batch_size=3
    )
    world.reset(0)
    assert_close(world.observe()[1]["t"], torch.tensor(starts))
    # element 0 crosses x = 10.5 and is reflected to 10; element 1 crosses y = 19 and is reflected to 20
    assert_close(world.step(None)[1]["t"], torch.tensor([[10.0, 0.0], [0.0, 20.0], [-4.5, -4.5]]), FLOAT32)
    assert_close(world.step(None)[1]["t"], torch.tensor([[9.0, 0.0], [0.0, 22.0], [-4.0, -4.0]]), FLOAT32)


def test_per_batch_objects_of_the_wrong_size_are_named():
    import pytest

    with pytest.raises(ValueError, match="object 't': start must be"):
        ArmWorld([1.0], [0.0], objects=[ObjectSpec("t", start=[[0.0, 0.0]] * 2)], batch_size=3)
    with pytest.raises(ValueError, match="object 't': bounds"):
        ObjectSpec("t", bounds=[[0.0, 0.0, -1.0, 1.0]])


class CountingWrapper(PlantWrapper):
    """Counts steps; everything else passes through."""

    def __init__(self, plant):
        super().__init__(plant)
        self.count = 0

    def step(self, action=None):
        self.count += 1
        return self.plant.step(action)

    def extra_state(self):
        return {"count": self.count}

    def load_extra_state(self, state):
        self.count = state["count"]


def test_a_plant_wrapper_delegates_and_checkpoints_its_own_state():
    plain, wrapped = (ArmWorld([1.0, 1.0], [10.0, 20.0], dt=0.5, noise={"joint_angles": 0.1}) for _ in range(2))
    wrapper = CountingWrapper(wrapped)
    assert wrapper.batch_size == plain.batch_size and wrapper.angles is wrapped.angles  # attributes pass through
    torch.testing.assert_close(wrapper.reset(3)["joint_angles"], plain.reset(3)["joint_angles"])
    action = torch.tensor([[0.2, -0.1]])
    for _ in range(2):
        torch.testing.assert_close(wrapper.step(action)[0]["joint_angles"], plain.step(action)[0]["joint_angles"])
    state = wrapper.state_dict()
    assert state["count"] == 2 and "plant" in state
    expected = [wrapper.step(action)[0]["joint_angles"] for _ in range(2)]
    wrapper.load_state_dict(state)
    assert wrapper.count == 2
    resumed = [wrapper.step(action)[0]["joint_angles"] for _ in range(2)]
    for a, b in zip(expected, resumed, strict=True):
        assert torch.equal(a, b)  # the wrapped plant's generator was restored too
