"""The ``tool_use`` task (issue 15, ``fig:example_tool_use``): its discrete model, its scenes, and seeded runs.

The default tier runs one short scene (seed 9, 300 steps); the ``slow`` tier runs the issue's ten seeds for the task's
1500 steps. Bounds are the measured values with a small margin, never looser than what the full run shows (the
figures are in ``docs/tasks.md``).
"""

from __future__ import annotations

import pytest
import torch

from models.tool_use import discrete
from models.tool_use.model import BALL, HAND, VIRTUAL
from models.tool_use.world import directions
from pcaif.hierarchy.tools import ANGLE, LENGTH, rototranslate
from pcaif.runner import resolve_config
from tests.common import run_task


def test_the_discrete_model_is_normalised():
    plan = resolve_config("tool_use").plan
    B = discrete.transitions(plan)
    torch.testing.assert_close(B.sum(0), torch.ones(B.shape[1:]))
    for A in discrete.likelihoods(plan):
        torch.testing.assert_close(A.sum(0), torch.ones(A.shape[1]))


def first_action(agent, grasped: int, tip: int) -> int:
    agent.step({"grasped": torch.tensor([grasped]), "tip": torch.tensor([tip])})
    return int(agent.action[0, 0])


def test_the_plan_reaches_for_the_stick_then_brings_its_tip_to_the_ball_and_keeps_it_there():
    """From ``D`` (stick free): to the stick, while it is not held; once the grasp is observed: to the ball, also once the
    tip is there (staying would let the ball roll off)."""
    agent = discrete.discrete_agent(resolve_config("tool_use").plan, batch_size=1)
    assert [first_action(agent, 0, 0) for _ in range(3)] == [discrete.TO_TOOL] * 3
    assert [first_action(agent, 1, 0) for _ in range(2)] == [discrete.TO_BALL] * 2
    assert [first_action(agent, 1, 1) for _ in range(2)] == [discrete.TO_BALL] * 2


def test_each_scene_draws_its_own_directions_at_the_configured_speeds():
    cfg = resolve_config("tool_use", {"seeds": 4, "seed": 3})
    stick, ball = directions(cfg)
    torch.testing.assert_close(stick.norm(dim=-1), torch.full((4,), cfg.tool.speed, dtype=stick.dtype))
    torch.testing.assert_close(ball.norm(dim=-1), torch.full((4,), cfg.scene.ball_speed, dtype=ball.dtype))
    again, _ = directions(resolve_config("tool_use", {"seeds": 1, "seed": 4}))
    torch.testing.assert_close(again[0], stick[1])  # scene k is seed + k's, whatever the batch
    assert len({(round(float(a), 6), round(float(b), 6)) for a, b in stick}) == 4


@pytest.fixture(scope="module")
def short_run():
    """Seed 9, 300 steps (about 7 s): ``(job, data)``, shared by the tests of one short scene."""
    return run_task("tool_use", seed=9, steps=300)


def test_a_short_seeded_run_grasps_the_stick_reaches_the_ball_and_infers_the_length(short_run):
    """Seed 9, 300 steps (about 7 s). Measured: grasped at step 71, the tip within 30 of the ball at step 92, the length
    within 1 %, the tip 21.0 from the ball on average over steps 200–300, still closing in (in the ten-seed run this
    seed's last 500 steps average 16.4, its grasp and first reach are the same steps)."""
    job, data = short_run
    m = job.metrics(data)
    assert m["tool_grasped"] == [True] and 0 < m["steps_to_grasp"][0] <= 80, m
    assert 0 < m["steps_to_ball"][0] <= 100, m
    assert m["tool_length_error_rel"][0] < 0.01, m
    tip = (data["info/stick_tip"] - data["info/ball"]).norm(dim=-1)[200:, 0]
    assert float(tip.mean()) < 22.0, float(tip.mean())


def test_the_ball_pathway_stays_a_rigid_arm_holding_a_rigid_stick(short_run):
    """Seed 9, 300 steps (the tip at the ball from step ~90). Oracles: geometry. Every believed hand orientation is a
    unit vector, and the ball pathway's virtual tip lies where its hand frame and its ``[θ, l]`` put it
    (``rototranslate``), with ``l`` the stick's real length. When the ``reach`` level's intention sent gradient to its
    targets (the self's hand pulled toward the ball pathway's pulled the ball pathway's toward the self's), the two hands'
    orientations parted from step ~195 to norms 1.22 (self) and 0.66 (ball pathway), the virtual link stretched by
    70-116 and the ball pathway's length belief fell to 169 (ten seeds, last 500 steps). Measured now over steps
    200-300: norms within 0.016 of 1, the stretch at most 4.7, the length at most 4.3 % off (still settling)."""
    job, data = short_run
    scale, window = job.cfg.body.unit_length(), slice(200, None)
    hands = data["mu_x/extrinsic"][window, 0, 0, :, HAND]  # (T, E, 4)
    norms = hands[..., 2:].norm(dim=-1)
    assert float((norms - 1).abs().max()) < 0.05, norms.min(0).values  # the OrientationNorm constraint's Π 3 allows a little
    tool = data["mu_x/tool_intrinsic"][window, 0, 0, VIRTUAL.index(BALL)]  # (T, 2): [θ, l]
    tip = data["mu_x/tool_extrinsic"][window, 0, 0, VIRTUAL.index(BALL), :2]
    predicted = rototranslate(tool[:, ANGLE], tool[:, LENGTH], hands[:, BALL])[:, :2]
    stretch = (tip - predicted).norm(dim=-1) * scale
    assert float(stretch.max()) < 10.0, float(stretch.max())  # the elastic link under motion (Π_e 0.75): a few units
    length = tool[:, LENGTH] * scale
    assert float((length / job.cfg.tool.length - 1).abs().max()) < 0.05, length  # the bound on the length


@pytest.fixture(scope="module")
def ten_seeds():
    job, data = run_task("tool_use", seeds=10)
    return job.metrics(data)


@pytest.mark.slow
def test_ten_seeds_grasp_the_stick_bring_its_tip_to_the_ball_and_learn_its_length(ten_seeds):
    """The issue's ten seeds (reference code: grasped in 1 of 4 seeds at step 5465, the tip never within 30)."""
    m = ten_seeds
    assert m["grasped"] == 10 and max(m["steps_to_grasp"]) <= 95, m  # measured 52-93
    assert sum(s > 0 for s in m["steps_to_ball"]) == 10 and max(m["steps_to_ball"]) <= 200, m  # measured 74-175
    assert max(m["tool_length_error_rel"]) < 0.015, m  # measured 0.03-1.1 %
    assert max(m["mean_tip_ball_dist_last500"]) < 30.0, m  # measured 16.3-29.6


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True, reason="the tip lags the moving ball: 16.3-29.6 over the last 500 steps (0 of 10 < 15; docs/tasks.md)"
)
def test_ten_seeds_keep_the_tip_within_15_of_the_ball(ten_seeds):
    assert sum(d < 15.0 for d in ten_seeds["mean_tip_ball_dist_last500"]) >= 9, ten_seeds
