"""Targets out of reach and objects kept in a workspace.

Oracles: closed forms for the bounded pull, the reach sensor and the reflection off walls (a straight line
folded into the box); rollouts for the behaviour the issue asks for (an unreachable target leaves the arm
stretched toward it, with finite beliefs, on the IE arm and on the affordances arm); a seeded determinism check.
"""

from __future__ import annotations

import math

import pytest
import torch

from pcaif import ArmWorld, ObjectSpec, rollout
from pcaif.bodies import IEArmSettings, build_ie_arm
from pcaif.bodies.arm import ReachSensor
from pcaif.config import IntegratorSettings
from pcaif.hierarchy import ExtrinsicAttractor
from pcaif.hierarchy.dynamics import PULL_RADIUS, saturate
from pcaif.plants.objects import MovingObjects, reflect
from pcaif.rollout import Recorder
from tests.common import EXACT, assert_close, run_task

FAR = 5000.0  #: ten times the default IE arm's length (500)
DIRECTIONS_DEG = (0.0, 45.0, 90.0, 180.0)


# closed forms


def test_the_pull_is_linear_within_its_radius_and_bounded_beyond():
    d = torch.tensor([[0.3, -0.4], [3.0, 4.0], [-60.0, 80.0]], dtype=torch.float64)  # lengths 0.5, 5, 100
    r = 2.0
    expected = torch.stack([d[0], d[1] * r / 5.0, d[2] * r / 100.0])
    assert_close(saturate(d, r), expected, EXACT)
    assert torch.equal(saturate(d[:1], r), d[:1])  # the identity, bit for bit, inside the radius

    attractor = ExtrinsicAttractor([0], gain=0.5)
    x = torch.zeros(3, 1, 1, 4, dtype=torch.float64)  # three agents, the link at the origin
    v = d.reshape(3, 1, 1, 2)  # the target of each
    pull = attractor(x, v)[:, 0, 0, :2]
    assert_close(pull, 0.5 * saturate(d, PULL_RADIUS), EXACT)
    assert_close(pull.norm(dim=-1).max(), torch.tensor(0.5 * PULL_RADIUS, dtype=torch.float64), EXACT)
    assert_close(ExtrinsicAttractor([0], gain=0.5, radius=None)(x, v)[:, 0, 0, :2], 0.5 * d, EXACT)
    with pytest.raises(ValueError, match="radius"):
        ExtrinsicAttractor([0], radius=0.0)


def test_the_reach_sensor_sees_far_points_at_the_edge_of_the_reach():
    sensor = ReachSensor(["hand", "ball"], "arm", "vision", scale=0.5, stack=True, reach=1.0)
    hand, ball = torch.tensor([[0.6, 0.8]]), torch.tensor([[30.0, -40.0]])  # seen at 0.5x: |.| 0.5 and 25
    seen, _ = sensor.read({"hand": hand, "ball": ball})  # (B, 1, 2, 2)
    assert torch.equal(seen[0, 0, 0], 0.5 * hand[0])  # inside the reach: unchanged
    assert_close(seen[0, 0, 1], torch.tensor([0.6, -0.8]), {"rtol": 1e-6, "atol": 1e-6})  # on the edge, same direction
    with pytest.raises(ValueError, match="reach sensor"):
        ReachSensor(["hand", "ball"], "arm", "vision", reach=1.0)  # two sources as orders
    moving = ReachSensor("ball", "arm", "vision", orders=2, dt=0.5, reach=1.0)  # the velocity of the seen point
    first, history = moving.read({"ball": torch.tensor([[0.6, 0.0]], dtype=torch.float64)})
    moving.commit(history)
    second, _ = moving.read({"ball": torch.tensor([[3.0, 0.0]], dtype=torch.float64)})  # beyond the reach: seen at (1, 0)
    assert_close(second[0], torch.tensor([[1.0, 0.0], [0.8, 0.0]], dtype=torch.float64), EXACT)  # (1 − 0.6) / 0.5


def folded_line(start: float, velocity: float, lo: float, hi: float, t: int) -> float:
    """The oracle: the unfolded position ``start + t v`` mapped into ``[lo, hi]`` by a triangle wave."""
    width = hi - lo
    u = (start + t * velocity - lo) % (2 * width)
    return lo + (u if u <= width else 2 * width - u)


@pytest.mark.parametrize("velocity", [(1.7, -0.9), (23.0, 37.0)], ids=["slow", "faster-than-the-box"])
def test_a_bouncing_object_follows_the_folded_line_and_stays_in_its_box(velocity):
    box = [-10.0, -5.0, 10.0, 15.0]
    spec = ObjectSpec("ball", motion="linear", start=[3.0, 2.0], velocity=list(velocity), bounds=box)
    objects = MovingObjects([spec], batch_size=1, dtype=torch.float64)
    objects.reset(torch.Generator().manual_seed(0))
    for t in range(1, 2001):
        objects.step()
        position = objects.position[0, 0]
        assert box[0] <= position[0] <= box[2] and box[1] <= position[1] <= box[3], (t, position)
        if t % 97 == 0 or t == 2000:
            expected = [folded_line(s, v, lo, hi, t) for s, v, lo, hi in zip(spec.start, velocity, box[:2], box[2:], strict=True)]
            assert_close(position, torch.tensor(expected, dtype=torch.float64), {"rtol": 1e-9, "atol": 1e-9})


def test_reflect_counts_the_walls_it_bounces_off():
    lo, hi = torch.tensor(-5.0), torch.tensor(5.0)
    x = torch.tensor([0.0, 5.0, 6.0, -6.0, 16.0, 26.0, -26.0])
    folded, odd = reflect(x, lo, hi)
    assert folded.tolist() == [0.0, 5.0, 4.0, -4.0, -4.0, 4.0, -4.0]
    assert odd.tolist() == [False, False, True, True, False, True, True]
    inf = torch.tensor(math.inf)
    assert torch.equal(reflect(x, -inf, inf)[0], x)


def test_a_linear_object_must_start_inside_its_bounds():
    with pytest.raises(ValueError, match="outside its bounds"):
        ObjectSpec("ball", motion="linear", start=[20.0, 0.0], bounds=[-10.0, -10.0, 10.0, 10.0])


def test_bouncing_objects_are_deterministic_under_a_seed():
    spec = ObjectSpec(
        "ball", motion="linear", start=[0.0, 0.0], velocity=[3.1, -1.3], start_jitter=4.0, bounds=[-6.0, -6.0, 6.0, 6.0]
    )

    def path(seed: int) -> torch.Tensor:
        world = ArmWorld([1.0], [0.0], objects=[spec], batch_size=4)
        world.reset(seed)
        return torch.stack([world.step(None)[1]["ball"] for _ in range(300)])

    first = path(3)
    assert torch.equal(first, path(3))
    assert not torch.equal(first, path(4))
    assert bool((first.abs() <= 6.0).all())


# rollouts


def ie_arm_toward_far_targets(steps: int):
    """The default IE arm with one target per batch element, ``FAR`` away in each of ``DIRECTIONS_DEG``."""
    angles = torch.deg2rad(torch.tensor(DIRECTIONS_DEG, dtype=torch.float64))
    starts = (FAR * torch.stack([angles.cos(), angles.sin()], -1)).tolist()
    arm = IEArmSettings(targets=[{"name": "ball", "start": starts}])
    agent, plant, _ = build_ie_arm(arm, IntegratorSettings(), batch_size=len(starts))
    recorder = Recorder(keep_info=["hand"])
    rollout(agent, plant, steps, seed=0, callbacks=[recorder], progress=False)
    return agent, recorder.data["info/hand"][-1], sum(arm.body.lengths)


def assert_stretched_toward(hand: torch.Tensor, directions_deg, length: float, max_deg: float, min_reach: float = 0.95):
    """The hand ``(B, 2)`` lies at ``min_reach`` of ``length`` or more, within ``max_deg`` of each direction."""
    angle = torch.rad2deg(torch.atan2(hand[:, 1], hand[:, 0]))
    error = torch.remainder(angle - torch.tensor(directions_deg, dtype=angle.dtype) + 180.0, 360.0) - 180.0
    assert bool((error.abs() <= max_deg).all()), error
    assert bool((hand.norm(dim=-1) >= min_reach * length).all()), hand.norm(dim=-1) / length


def test_the_ie_arm_reaches_out_toward_an_unreachable_target():
    """Before the bounded pull the beliefs diverged within 15 steps (the linear pull grows with the distance)."""
    agent, hand, length = ie_arm_toward_far_targets(250)
    assert all(bool(torch.isfinite(t).all()) for pair in agent.beliefs().values() for t in pair if t is not None)
    assert_stretched_toward(hand, DIRECTIONS_DEG, length, max_deg=10.0)


@pytest.mark.slow
def test_the_ie_arm_ends_stretched_toward_an_unreachable_target():
    agent, hand, length = ie_arm_toward_far_targets(1500)
    assert all(bool(torch.isfinite(t).all()) for pair in agent.beliefs().values() for t in pair if t is not None)
    assert_stretched_toward(hand, DIRECTIONS_DEG, length, max_deg=6.0)


def test_the_affordances_arm_reaches_out_toward_an_unreachable_square():
    """A square standing far beyond the reach: before the reach sensor the beliefs diverged within 15 steps."""
    job, data = run_task("affordances", steps=300, workspace=[], square_start=[-3000.0, 0.0], square_velocity=[0.0, 0.0])
    assert bool(torch.isfinite(data["mu_x/arm"]).all())
    assert_stretched_toward(data["info/hand"][-1], [180.0], sum(job.cfg.lengths), max_deg=10.0)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_affordances_runs_long_with_its_objects_inside_the_walls(seed):
    """The issue: ``pcaif run affordances --steps 3000`` diverged at step ~1504 once the square had left the reach."""
    job, data = run_task("affordances", steps=3000, seed=seed)
    assert bool(torch.isfinite(data["mu_x/arm"]).all())
    xmin, ymin, xmax, ymax = job.cfg.workspace
    for name in ("ball", "square"):
        path = data[f"info/{name}"]  # (T, B, 2)
        assert bool(((path[..., 0] >= xmin) & (path[..., 0] <= xmax) & (path[..., 1] >= ymin) & (path[..., 1] <= ymax)).all())


#: the largest angle (rad) between a far object and its entity's angle belief: at 400–930 units from the base the
#: object's direction turns by at most 0.5 / 400 rad a step, and the belief follows it within a few steps (5e-4 measured)
DIRECTION_TOLERANCE = 0.01


def test_dynamic_inference_sees_objects_beyond_the_reach_in_their_direction():
    """Without walls both objects leave the 1-DoF arm's reach (200) for good; seen at the edge of the reach, each
    entity's angle belief stays on its object's direction (its polar angle, the closed form of where a 1-DoF arm
    points at it). Seen where they are, the angle beliefs wound without end once the objects were past ~660."""
    job, data = run_task("dynamic_inference", steps=1800, workspace=[])
    angles = data["mu_x/arm"][:, 0, 0, :, 0]  # (T, entities): self, ball, square
    assert bool(torch.isfinite(data["mu_x/arm"]).all())
    for m, name in enumerate(("ball", "square")):
        seen = data[f"info/{name}"][:, 0]  # (T, 2)
        far = seen.norm(dim=-1) > 2 * job.cfg.length
        assert int(far.sum()) > 1000 and float(seen.norm(dim=-1).max()) > 900  # past ~660 from step ~1300
        off = angles[:, m + 1] - torch.atan2(seen[:, 1], seen[:, 0])
        assert float(torch.atan2(torch.sin(off), torch.cos(off))[far].abs().max()) < DIRECTION_TOLERANCE


def test_dynamic_inference_keeps_its_objects_inside_the_walls():
    job, data = run_task("dynamic_inference", steps=500, ball_velocity=[-3.0, 1.4], square_velocity=[3.0, -1.4])
    xmin, ymin, xmax, ymax = job.cfg.workspace
    for name in ("ball", "square"):
        path = data[f"info/{name}"]  # (T, B, 2)
        assert float(path[..., 0].min()) < xmin + 50 and float(path[..., 0].max()) > xmax - 50  # it reaches the walls
        assert bool(((path[..., 0] >= xmin) & (path[..., 0] <= xmax) & (path[..., 1] >= ymin) & (path[..., 1] <= ymax)).all())


@pytest.mark.parametrize("task", ["dynamic_inference", "affordances"])
@pytest.mark.parametrize("workspace", [[410.0, 410.0, -410.0, -410.0], [-400.0, -400.0, 400.0], [0.0, 0.0, 15.0, 15.0]])
def test_a_bad_workspace_is_refused_by_name(task, workspace):
    """Inverted, short, or too small for the objects: refused when the config resolves, naming ``workspace``."""
    from pcaif import ConfigError
    from pcaif.runner import resolve_config

    with pytest.raises(ConfigError, match="workspace must be"):
        resolve_config(task, {"workspace": workspace})
