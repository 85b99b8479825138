"""Gymnasium and MuJoCo at the boundary: the body reader against MuJoCo's kinematics, GymPlant on Reacher-v5,
and angles sensed as cosines and sines against oracle angles that cross ±π."""

from __future__ import annotations

import importlib.util
import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

gymnasium = pytest.importorskip("gymnasium")
mujoco = pytest.importorskip("mujoco")

from pcaif.bodies import body_from_mujoco  # noqa: E402
from pcaif.core.angles import AngleSensor, unwrap_angles  # noqa: E402
from pcaif.core.sensors import Sensor, SensorMap  # noqa: E402
from pcaif.plants import GymPlant, Plant, reacher_observation  # noqa: E402
from tests.common import EXACT, FLOAT32, assert_close  # noqa: E402

POSTURES = 20
DOC = Path(__file__).resolve().parent.parent / "docs" / "gym.md"

THREE_LINKS = """
<mujoco model="three_links">
  <compiler angle="degree"/>
  <worldbody>
    <body name="upper" pos="0 0 0.1">
      <joint name="shoulder" type="hinge" axis="0 0 1" range="-90 90"/>
      <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.02"/>
      <body name="fore" pos="0.4 0 0">
        <joint name="elbow" type="hinge" axis="0 0 1" range="-150 120"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02"/>
        <body name="hand" pos="0.3 0 0">
          <joint name="wrist" type="hinge" axis="0 0 1" range="-60 60"/>
          <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.02"/>
          <site name="tip" pos="0.2 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""

# a rotated, shifted base; a link off its body's x axis; a joint whose reference angle is not 0
FOLDED = """
<mujoco model="folded">
  <compiler angle="degree"/>
  <worldbody>
    <body name="upper" pos="0.3 -0.2 0.5" euler="0 0 30">
      <joint name="shoulder" type="hinge" axis="0 0 1" pos="0.05 0 0"/>
      <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.02"/>
      <body name="fore" pos="0.4 0.1 0" euler="0 0 -20">
        <joint name="elbow" type="hinge" axis="0 0 1" range="-150 150" ref="10"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02"/>
        <site name="tip" pos="0.25 -0.05 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""

NOT_PLANAR = {
    "axis": '<joint name="a" type="hinge" axis="0 1 0"/>',
    "leaves the plane": '<joint name="a" type="hinge" axis="0 0 1"/><body name="c" pos="0.3 0 0.1"><geom size="0.1"/></body>',
}


def reacher_model():
    return gymnasium.make("Reacher-v5").unwrapped.model


def random_qpos(model, generator: np.random.Generator, joints) -> np.ndarray:
    """``qpos0`` with every chosen hinge at a uniform angle inside its range (``±π`` when unlimited)."""
    qpos = model.qpos0.copy()
    for name in joints:
        j = model.joint(name).id
        lo, hi = model.jnt_range[j] if model.jnt_limited[j] else (-math.pi, math.pi)
        qpos[model.jnt_qposadr[j]] = generator.uniform(lo, hi)
    return qpos


# ---------------------------------------------------------------------- body_from_mujoco vs mj_kinematics
@pytest.mark.parametrize(
    ("xml", "tip", "points"),
    [
        (None, "fingertip", ["body1", "fingertip"]),
        (THREE_LINKS, "tip", ["fore", "hand", "tip"]),
        (FOLDED, "tip", ["fore", "tip"]),
    ],
    ids=["reacher", "three_links", "folded"],
)
def test_body_matches_mujoco_forward_kinematics(xml, tip, points):
    model = reacher_model() if xml is None else mujoco.MjModel.from_xml_string(xml)
    body = body_from_mujoco(model, tip=tip)
    data, generator = mujoco.MjData(model), np.random.default_rng(0)
    qpos = np.stack([random_qpos(model, generator, body.joint_names) for _ in range(POSTURES)])
    expected = []
    for q in qpos:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        expected.append([(data.site(p) if _is_site(model, p) else data.body(p)).xpos[:2].copy() for p in points])
    ends = body.ends(body.angles(torch.from_numpy(qpos)))  # (20, J, 2), float64
    assert_close(ends, torch.from_numpy(np.array(expected)), EXACT)


def _is_site(model, name: str) -> bool:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) < 0


def test_reacher_body_reads_lengths_limits_and_skips_the_target_slides():
    body = body_from_mujoco(reacher_model(), tip="fingertip")
    assert body.joint_names == ("joint0", "joint1") and body.qpos_index == (0, 1)
    assert body.base == (0.0, 0.0, 0.0) and body.offset_deg == (0.0, 0.0)
    assert body.spec.parents == [-1, 0]
    assert_close(torch.tensor(body.spec.lengths), torch.tensor([0.1, 0.11]), EXACT)
    assert body.spec.limits_deg[0] == [-math.inf, math.inf]  # joint0 is not limited
    assert_close(torch.tensor(body.spec.limits_deg[1]), torch.tensor([-1.0, 1.0]) * math.degrees(3.0), EXACT)
    assert body_from_mujoco(reacher_model()).spec.lengths == body.spec.lengths  # the tip defaults to the only child body


def test_three_links_lengths_and_limits_are_the_xml_ones():
    body = body_from_mujoco(mujoco.MjModel.from_xml_string(THREE_LINKS), tip="tip")
    assert body.joint_names == ("shoulder", "elbow", "wrist") and body.spec.names == ["upper", "fore", "hand"]
    assert_close(torch.tensor(body.spec.lengths), torch.tensor([0.4, 0.3, 0.2]), EXACT)
    assert_close(torch.tensor(body.spec.limits_deg), torch.tensor([[-90.0, 90.0], [-150.0, 120.0], [-60.0, 60.0]]), EXACT)


def test_folded_offsets_map_the_ranges_and_the_reference_pose():
    model = mujoco.MjModel.from_xml_string(FOLDED)
    body = body_from_mujoco(model, tip="tip")
    # link 0 runs from the shoulder (0.05, 0) to the elbow (0.4, 0.1) in the base body's frame, turned by 30°
    turn = math.radians(30.0)
    shoulder = (0.3 + 0.05 * math.cos(turn), -0.2 + 0.05 * math.sin(turn))
    assert body.base == pytest.approx((*shoulder, 30.0 + math.degrees(math.atan2(0.1, 0.35))), abs=1e-10)
    at_upper = model.qpos0.copy()
    at_upper[body.qpos_index[1]] = model.jnt_range[model.joint("elbow").id][1]
    angles = torch.rad2deg(body.angles(torch.from_numpy(np.stack([model.qpos0, at_upper]))))
    assert_close(angles[0], torch.tensor(body.spec.init_deg, dtype=torch.float64), EXACT)  # qpos0 is the initial posture
    assert angles[1, 1].item() == pytest.approx(body.spec.limits_deg[1][1])  # the range's end is the limit


@pytest.mark.parametrize("case", sorted(NOT_PLANAR))
def test_non_planar_model_is_refused(case):
    xml = f'<mujoco><worldbody><body name="b">{NOT_PLANAR[case]}<geom size="0.1"/></body></worldbody></mujoco>'
    with pytest.raises(ValueError, match=case):
        body_from_mujoco(mujoco.MjModel.from_xml_string(xml))


def test_bad_names_and_joints_are_refused():
    model = reacher_model()
    with pytest.raises(ValueError, match="'target_x' is a slide joint"):
        body_from_mujoco(model, joints=["joint0", "target_x"])
    with pytest.raises(ValueError, match="'joint1' lies between the root and the tip"):
        body_from_mujoco(model, joints=["joint0"], tip="fingertip")
    with pytest.raises(ValueError, match="tip 'nowhere'"):
        body_from_mujoco(model, tip="nowhere")


# ---------------------------------------------------------------------- GymPlant on Reacher-v5
def reacher(seed: int = 0, **kwargs) -> GymPlant:
    return GymPlant("Reacher-v5", 3, seed=seed, observation=reacher_observation, dtype=torch.float64, **kwargs)


def test_reacher_observations_are_the_simulators_state():
    plant = reacher()
    assert isinstance(plant, Plant)
    obs = plant.last_observation
    assert {k: tuple(v.shape) for k, v in obs.items()} == {
        k: (3, 2) for k in ("joint_angles", "joint_cos", "joint_sin", "joint_velocities", "target", "fingertip")
    }
    for i, env in enumerate(plant.env.envs):
        data = env.unwrapped.data
        assert_close(obs["fingertip"][i], torch.from_numpy(data.body("fingertip").xpos[:2].copy()), EXACT)
        assert_close(obs["target"][i], torch.from_numpy(data.body("target").xpos[:2].copy()), EXACT)
        assert_close(obs["joint_angles"][i], torch.from_numpy(data.qpos[:2].copy()), EXACT)  # |q| < π after a reset
    body = body_from_mujoco(plant.env.envs[0].unwrapped.model, tip="fingertip")
    assert_close(body.ends(obs["joint_angles"])[:, -1], obs["fingertip"], EXACT)


def test_seeding_is_deterministic_per_env():
    actions = torch.rand(10, 3, 2, generator=torch.Generator().manual_seed(0), dtype=torch.float64) * 2 - 1
    a, b = reacher(seed=7), reacher(seed=7)
    assert not torch.equal(a.last_observation["target"][0], a.last_observation["target"][1])  # env i gets seed + i
    for action in actions:
        obs_a, obs_b = a.step(action)[0], b.step(action)[0]
        assert all(torch.equal(obs_a[k], obs_b[k]) for k in obs_a)
    single = GymPlant("Reacher-v5", 1, seed=8, observation=reacher_observation, dtype=torch.float64)
    assert torch.equal(single.last_observation["target"][0], a.reset(7)["target"][1])  # row 1 of seed 7 is seed 8


def test_actions_are_clipped_to_the_action_space():
    big = torch.tensor([[5.0, -5.0], [0.5, 9.0], [-3.0, 0.2]], dtype=torch.float64)
    a, b = reacher(env_kwargs={"reward_control_weight": 0.1}), reacher(env_kwargs={"reward_control_weight": 0.1})
    obs_a, info = a.step(big)
    obs_b, _ = b.step(big.clamp(-1.0, 1.0))
    assert all(torch.equal(obs_a[k], obs_b[k]) for k in obs_a)
    assert_close(info["reward_ctrl"], -0.1 * (big.clamp(-1, 1) ** 2).sum(1), FLOAT32)  # the env saw the clipped action
    assert_close(info["reward"], info["reward_dist"] + info["reward_ctrl"], FLOAT32)


def test_episode_returns_are_the_sums_of_the_rewards():
    plant, generator = reacher(), torch.Generator().manual_seed(1)
    rewards = []
    for t in range(50):  # Reacher-v5 truncates at 50 steps
        _, info = plant.step(torch.rand(3, 2, generator=generator, dtype=torch.float64) * 2 - 1)
        rewards.append(info["reward"])
        assert info["truncated"].all() == (t == 49) and not info["terminated"].any()
    total = torch.stack(rewards).sum(0)
    assert len(plant.episode_returns) == 1
    assert_close(plant.episode_returns[0], total, EXACT)
    assert_close(info["return"], total, EXACT)
    assert torch.equal(plant.returns, torch.zeros(3, dtype=torch.float64))  # the next episode has begun
    assert not torch.equal(info["final_fingertip"], plant.last_observation["fingertip"])  # SAME_STEP autoreset


def test_state_dict_replays_the_run():
    plant, generator = reacher(), torch.Generator().manual_seed(2)
    actions = torch.rand(30, 3, 2, generator=generator, dtype=torch.float64) * 2 - 1
    for action in actions[:20]:
        plant.step(action)
    resumed = reacher(seed=99)
    resumed.load_state_dict(plant.state_dict())
    for action in actions[20:]:
        obs, obs_resumed = plant.step(action)[0], resumed.step(action)[0]
    assert all(torch.equal(obs[k], obs_resumed[k]) for k in obs)
    state = plant.state_dict()
    state["last_observation"]["target"] += 1.0
    with pytest.raises(RuntimeError, match="did not reproduce"):
        resumed.load_state_dict(state)
    unseeded = GymPlant("Reacher-v5", 3, seed=None, observation=reacher_observation)
    with pytest.raises(NotImplementedError, match="never reset with a seed"):
        resumed.load_state_dict(unseeded.state_dict())


@pytest.mark.parametrize(
    ("action", "match"),
    [(torch.zeros(2, 2), r"expected shape \(3, 2\), got \(2, 2\)"), (torch.full((3, 2), math.nan), "NaN")],
    ids=["shape", "nan"],
)
def test_bad_actions_are_refused(action, match):
    with pytest.raises(ValueError, match=match):
        reacher().step(action)


def test_doc_example_runs():
    block = re.search(r"```python\n(.*?)```", DOC.read_text(), re.S).group(1)
    scope = {}
    exec(compile(block, str(DOC), "exec"), scope)
    assert scope["info"]["truncated"].all() and scope["plant"].episode_returns[0].shape == (4,)


def test_modules_import_without_gymnasium_and_mujoco(monkeypatch):
    monkeypatch.setitem(sys.modules, "gymnasium", None)
    monkeypatch.setitem(sys.modules, "mujoco", None)
    for name in ("pcaif.plants.gym", "pcaif.bodies.mujoco"):
        spec = importlib.util.find_spec(name)
        spec.loader.exec_module(importlib.util.module_from_spec(spec))  # a fresh copy, not put in sys.modules


# ---------------------------------------------------------------------- angles across ±π
def oracle_angles(steps: int = 12) -> torch.Tensor:
    """``(T, B=2, J=2)`` angles: joints that turn through ±π both ways, one of them for more than a turn."""
    t = torch.arange(steps, dtype=torch.float64).view(-1, 1, 1)
    start = torch.tensor([[2.8, -2.9], [0.0, 3.0]], dtype=torch.float64)
    speed = torch.tensor([[0.7, -0.4], [0.3, 0.25]], dtype=torch.float64)
    return start + speed * t


def cos_sin(angles: torch.Tensor) -> dict[str, torch.Tensor]:
    return {"cos": torch.cos(angles), "sin": torch.sin(angles)}


def test_unwrap_angles_follows_previous_across_pi():
    angles = oracle_angles()
    previous = None
    for theta in angles:
        previous = unwrap_angles(torch.cos(theta), torch.sin(theta), previous)  # the first: wrapped, as theta[0] is
        assert_close(previous, theta, EXACT)
    wrapped = unwrap_angles(torch.tensor([[-1.0, 1.0]]), torch.tensor([[-0.0, 0.0]]))
    assert_close(wrapped, torch.tensor([[math.pi, 0.0]]), EXACT)  # (−π, π]: −π is π


def test_angle_sensor_is_continuous_across_pi():
    angles = oracle_angles()
    dt = 0.5
    sensors = SensorMap(
        [
            AngleSensor("cos", "sin", "arm", "angles", velocity_key="vel"),
            AngleSensor("cos", "sin", "arm", "differenced", dt=dt, orders=2),
            Sensor("vel", "arm", "vel"),
        ]
    )
    velocity = torch.full_like(angles[0], 0.125)
    for t, theta in enumerate(angles):
        inputs, pending = sensors.read({**cos_sin(theta), "vel": velocity})
        assert inputs["arm"]["angles"].shape == (2, 2, 2)
        assert_close(inputs["arm"]["angles"], torch.stack([theta, velocity], 1), EXACT)
        assert_close(inputs["arm"]["differenced"][:, 0], theta, EXACT)
        expected_rate = (angles[t] - angles[t - 1]) / dt if t else torch.zeros_like(theta)
        assert_close(inputs["arm"]["differenced"][:, 1], expected_rate, EXACT)
        sensors.commit(pending)


def test_angle_sensor_state_resumes_and_read_does_not_commit():
    angles = oracle_angles()
    sensor = AngleSensor("cos", "sin", "arm", "angles")
    for theta in angles[:6]:
        sensor.commit(sensor.read(cos_sin(theta))[1])
    resumed = AngleSensor("cos", "sin", "arm", "angles")
    resumed.load_state_dict(sensor.state_dict())
    first, _ = resumed.read(cos_sin(angles[6]))
    again, _ = resumed.read(cos_sin(angles[6]))
    assert_close(first[:, 0], angles[6], EXACT)
    assert torch.equal(first, again)
    resumed.reset()
    assert (resumed.read(cos_sin(angles[6]))[0].abs() <= math.pi).all()  # after a reset: wrapped again


def bad_inputs():
    good = cos_sin(oracle_angles()[0])
    return {
        "shape": ({**good, "sin": torch.zeros(2, 3, dtype=torch.float64)}, r"'sin'.*\(2, 2\), got \(2, 3\)"),
        "not 2-D": ({**good, "cos": torch.zeros(2, dtype=torch.float64)}, r"'cos'.*got \(2,\)"),
        "nan": ({**good, "cos": torch.full((2, 2), math.nan, dtype=torch.float64)}, r"'cos'.*\(2, 2\) contains NaN"),
        "missing": ({"cos": good["cos"]}, "'sin' missing"),
    }


@pytest.mark.parametrize("case", sorted(bad_inputs()))
def test_angle_sensor_refuses_bad_inputs(case):
    obs, match = bad_inputs()[case]
    with pytest.raises(ValueError, match=match):
        AngleSensor("cos", "sin", "arm", "angles").read(obs)


def test_angle_sensor_refuses_another_batch_and_unwrap_names_its_argument():
    sensor = AngleSensor("cos", "sin", "arm", "angles")
    sensor.commit(sensor.read(cos_sin(oracle_angles()[0]))[1])
    with pytest.raises(ValueError, match=r"'cos' of shape \(3, 2\) has batch 3.*batch 2"):
        sensor.read(cos_sin(torch.zeros(3, 2, dtype=torch.float64)))
    c, s = torch.ones(2, 2), torch.zeros(2, 2)
    with pytest.raises(ValueError, match=r"previous: expected shape \(2, 2\), got \(3, 2\)"):
        unwrap_angles(c, s, torch.zeros(3, 2))
    with pytest.raises(ValueError, match=r"sin: shape \(2, 2\) contains NaN"):
        unwrap_angles(c, torch.full((2, 2), math.nan))
