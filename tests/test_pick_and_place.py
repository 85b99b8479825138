"""The ``pick_and_place`` task (issue 15, ``fig:example_grasping``): its discrete plan, its scenes, its metrics.

Targets (the issue): every seed picks the ball and places it within 20 of the goal [reference code: picked in 7
of 10 seeds, never placed]. The full ten-seed run (``pcaif run pick_and_place --set seeds=10``, slow tier)
places in 10/10 with no drop; the default tier runs seed 8 alone, whose ball first comes within reach at step
274, and asks what the full run shows for it (picked at 285, placed at 372). The plant's grasp rule is checked
in ``tests/test_grasp.py``.
"""

from __future__ import annotations

import pytest
import torch

from models.pick_and_place import discrete as plan
from models.pick_and_place.world import HELD, PLACED, ball_starts
from pcaif.config import ConfigError
from pcaif.runner import resolve_config
from tests.common import run_task


def outcome_plan(steps: list[dict[str, int]]) -> list[tuple[str, str]]:
    """The discrete agent's next intention and grip (argmax of the policy average) after each scripted outcome."""
    agent = plan.discrete_agent(resolve_config("pick_and_place").plan, batch_size=1)
    out = []
    for outcomes in steps:
        agent.step({k: torch.tensor([v]) for k, v in outcomes.items()})
        prior = agent.prior[0][0].view(*plan.SHAPE)  # the next state, averaged over the policies
        out.append((plan.INTENTIONS[int(prior.sum((1, 2, 3)).argmax())], plan.GRIPS[int(prior.sum((0, 2, 3)).argmax())]))
    return out


def test_the_plan_reaches_open_closes_at_the_ball_carries_closed_and_opens_at_the_goal():
    """Outcomes scripted as the plant would give them: the ball far, then touched, then held, then the hand at the
    goal, then placed. The plan (replanned every step) follows the sequence of the task, and rests at the end."""
    far, touch = {"touch": 0, "at_goal": 0, "ball": 0}, {"touch": 1, "at_goal": 0, "ball": 0}
    held, at_goal = {"touch": 1, "at_goal": 0, "ball": HELD}, {"touch": 1, "at_goal": 1, "ball": HELD}
    placed = {"touch": 1, "at_goal": 1, "ball": PLACED}
    got = outcome_plan([far, far, touch, held, held, at_goal, placed, placed])
    assert got == [
        ("to ball", "open"),
        ("to ball", "open"),
        ("to ball", "closed"),  # close while keeping to the moving ball
        ("to goal", "closed"),
        ("to goal", "closed"),
        ("stay", "open"),  # release at the goal
        ("stay", "open"),
        ("stay", "open"),  # and rest
    ]


def test_a_failed_grasp_is_retried_with_the_hand_open():
    """The ball still free after closing on it: the plan opens the hand again, and closes it again at the ball."""
    far, touch = {"touch": 0, "at_goal": 0, "ball": 0}, {"touch": 1, "at_goal": 0, "ball": 0}
    got = outcome_plan([far, touch, far, far, touch])
    assert got[1] == ("to ball", "closed") and got[2:4] == [("to ball", "open")] * 2 and got[4] == ("to ball", "closed")


def test_transitions_and_likelihoods_are_distributions():
    cfg = resolve_config("pick_and_place").plan
    B = plan.transitions(cfg)
    torch.testing.assert_close(B.sum(0), torch.ones(B.shape[1:]))
    for a in plan.likelihoods(cfg):
        torch.testing.assert_close(a.sum(0), torch.ones(a.shape[1]))


def test_each_scene_is_its_seeds_scene_and_starts_inside_the_box():
    """Batch equals loop: scene ``k`` of ``seeds=10`` is the scene of ``seed=k`` alone; starts lie in the box and the
    ball moves at the configured speed."""
    many = resolve_config("pick_and_place", {"seeds": 10})
    start, velocity = ball_starts(many)
    for k in (0, 3, 9):
        one = ball_starts(resolve_config("pick_and_place", {"seed": k}))
        assert torch.equal(one[0][0], start[k]) and torch.equal(one[1][0], velocity[k])
    box, r = torch.tensor(many.scene.box, dtype=start.dtype), many.scene.ball_radius
    assert ((start >= box[:2] + r) & (start <= box[2:] - r)).all()
    torch.testing.assert_close(velocity.norm(dim=-1), torch.full((10,), many.scene.ball_speed, dtype=velocity.dtype))


def test_bad_settings_are_named():
    with pytest.raises(ConfigError, match="batch_size: the batch is one scene per seed"):
        resolve_config("pick_and_place", {"seeds": 3, "batch_size": 2})
    with pytest.raises(ConfigError, match="body.links must be the links"):
        resolve_config("pick_and_place", {"body": {"links": [{"name": "arm", "parent": -1, "length": 1.0}]}})
    with pytest.raises(ConfigError, match="plan.arrive must be in \\(0, 1\\]"):
        resolve_config("pick_and_place", {"plan": {"arrive": 0.0}})


def test_metrics_count_picks_places_and_drops_on_a_hand_made_record():
    """Steps are 1-based (plant steps taken); a release away from the goal is a drop, one at the goal a placement."""
    job = __import__("pcaif.tasks", fromlist=["get_task"]).get_task("pick_and_place")(resolve_config("pick_and_place"))
    held = torch.tensor([0, 1, 1, 0, 0, 1, 1, 0, 0], dtype=torch.float64)  # grasped at 2, dropped at 4, regrasped at 6
    state = torch.tensor([0, 1, 1, 0, 0, 1, 1, 2, 2], dtype=torch.float64)  # released at the goal at 8
    hand = torch.zeros(9, 1, 2, dtype=torch.float64)
    ball = torch.tensor([[100.0, 0.0]] + [[0.0, 0.0]] * 8, dtype=torch.float64).view(9, 1, 2)
    data = {
        "info/held_ball": held.view(9, 1, 1),
        "info/ball_state": state.view(9, 1, 1),
        "info/grasp": hand,
        "info/ball": ball,
    }
    m = job.metrics(data)
    assert m["steps_to_pick"] == [2] and m["steps_to_place"] == [8] and m["drops"] == [1]
    assert m["picked"] == 1 and m["placed"] == 1 and m["successes"] == "1/1"
    assert m["min_hand_ball_dist"] == [100.0]  # before the first pick only
    assert m["first_in_reach"] == [1]


def test_a_seeded_scene_is_picked_and_placed():
    """Seed 8 alone (the ball first within reach at step 274): picked and placed as in the ten-seed run."""
    job, data = run_task("pick_and_place", seed=8, steps=400)
    m = job.metrics(data)
    assert m["first_in_reach"] == [274]
    assert 0 < m["steps_to_pick"][0] <= 290 and 0 < m["steps_to_place"][0] <= 400, m
    assert m["drops"] == [0] and m["successes"] == "1/1"


@pytest.mark.slow
def test_ten_seeds_pick_and_place():
    """``--set seeds=10``: every scene picked and placed, no drop (the issue's goal; reference 7/10 picked, none
    placed). In 8 of them the pick comes within 40 steps of the ball's first pass within reach (``first_in_reach``);
    the other two balls start within reach, moving, and the hand catches them on a later pass."""
    job, data = run_task("pick_and_place", seeds=10)
    m = job.metrics(data)
    assert m["successes"] == "10/10" and m["drops"] == [0] * 10, m
    late = [p - r for p, r in zip(m["steps_to_pick"], m["first_in_reach"], strict=True)]
    assert sum(d <= 40 for d in late) >= 8, m
