"""Every task meets its targets in a seeded run (the issue's table), and every config smoke-runs.

The long runs carry the ``slow`` marker (``pytest -m slow``); the default tier checks the same targets, or
reaching before the reference does, on shorter runs of the slow tasks.

Targets (reference code figures from DESIGN.md §5 in brackets):

* reach: within 1° by step 57 and a final error ≤ 0.002° [57 steps, 0.002°];
* track: mean lag over the second half < 3° [9.3°];
* affordances: ball touched (< 40) within 100 steps [~93] and the hand within 20 of the square over
  the last 50 steps [~51];
* random_reach (static): ≥ 98 % of 10 random targets within 7.5 [95–100 %], in < 150 steps on average
  [~150–190]; moving: ≥ 80 % of 20 tracked within 7.5 at the end [10–25 %];
* reach_avoid: within 20 before step 223, final error < 0.1 [223, 0.02], with or without its obstacle;
  with it, no link touches the square (planned path), and the obstacle constraint alone keeps it off too;
* random_reach avoid: ≥ 95 % of 10 trials reached without touching the obstacle [80–90 %];
* deep_reach: within 20 before step 628, final < 5 [628, 8.4];
* kinematic_tree: all four tips within 15 before step 4608 [4608] (in 400 steps);
* human_body: all three within 15 before step 3225 [3225, reaching only], never touching the ball;
* keep_orientation: final < 5, hand orientation never off by 2° or more;
* linear_motion, circular_motion: RMS distance from the path < 2 % of the arm's length, and the hand
  covers at least 85 % of the commanded path (it starts from rest, and the chain still loses a little).
"""

from __future__ import annotations

import pytest
import torch

from pcaif.runner import resolve_config
from pcaif.tasks import get_task, list_tasks
from tests.common import run_task


def run_metrics(task: str, **overrides):
    job, data = run_task(task, **overrides)
    return job.metrics(data)


def test_reach_matches_the_reference():
    m = run_metrics("reach", steps=100)
    assert 0 <= m["steps_to_1deg"] <= 57
    assert m["final_error_deg"] <= 0.002


def test_track_lags_under_three_degrees():
    m = run_metrics("track")
    assert m["mean_abs_lag_deg"] < 3.0


def test_track_with_a_static_cause_lags_like_the_paper():
    """The paper's static cause (eq:v_update) keeps a lag: the generalized cause is what removes it."""
    m = run_metrics("track", cause_orders=1)
    assert m["mean_abs_lag_deg"] > 3.0


@pytest.mark.parametrize("seed", [0, 1])
def test_affordances_touches_then_tracks(seed):
    m = run_metrics("affordances", seed=seed, batch_size=4, start_jitter=20.0)
    assert 0 <= m["ball_touched_step"] <= 100 and m["ball_touched_fraction"] == 1.0
    assert m["mean_hand_square_dist_last50"] < 20.0


@pytest.mark.slow
def test_random_reach_static_reaches_almost_every_target():
    metrics = run_metrics("random_reach", batch_size=10, steps=400)
    assert metrics["success_rate"] >= 0.98, metrics
    assert metrics["mean_steps_to_reach"] < 150, metrics  # the reference takes ~150–190


@pytest.mark.slow
def test_random_reach_moving_tracks_at_least_80_percent():
    """The issue asks ≥ 80 % (reference 10–25 %); seeds 0, 1, 2 give 95 %, 90 %, 90 %."""
    metrics = run_metrics("random_reach", mode="moving")
    assert metrics["success_rate"] >= 0.8 and metrics["final_error_median"] < 3.0, metrics


def test_reach_avoid_without_the_obstacle_is_within_20_before_the_reference_in_100_steps():
    """The default tier's short check: within 20 of the ball before step 100 (reference: step 223)."""
    m = run_metrics("reach_avoid", obstacles=[], steps=100)
    assert 0 <= m["steps_to_reach"] < 100 and m["final_error"] < 20.0, m


@pytest.mark.slow
def test_reach_avoid_reaches_the_ball_sooner_than_the_reference_without_the_obstacle():
    metrics = run_metrics("reach_avoid", obstacles=[])
    assert 0 <= metrics["steps_to_reach"] < 223 and metrics["final_error"] < 0.1, metrics


@pytest.mark.slow
def test_reach_avoid_obstacle_constraint_keeps_the_real_arm_out_of_the_square():
    """Without the planned path, the obstacle constraint (``obstacle_constraint.pi``) keeps the real arm off the
    square, where the repulsion alone lets it cross (clearance −34). It does not reach the ball: it rests on
    the square, so only the approach is checked: the hand ends nearer the ball than it started."""
    job, data = run_task(
        "reach_avoid", steps=200, planner={"enabled": False}, obstacle_constraint={"pi": 3.0}, repulsion={"gain": 0.0}
    )
    metrics = job.metrics(data)
    assert metrics["min_clearance"] > 0, metrics
    dist = data["info/ends"][:, 0, -1] - data["info/ball"][:, 0]
    assert float(dist[-1].norm()) < 0.5 * float(dist[0].norm()), metrics


@pytest.mark.slow
def test_reach_avoid_goes_round_the_square_and_reaches_sooner_than_the_reference():
    """The planned path of postures: within 20 of the ball before the reference's step 223, final error
    below 0.1, and no link ever touches the square (measured: step 66, 0.012, clearance 20.2)."""
    metrics = run_metrics("reach_avoid", steps=150)
    assert 0 <= metrics["steps_to_reach"] < 223 and metrics["final_error"] < 0.1, metrics
    assert metrics["min_clearance"] > 0, metrics


@pytest.mark.slow
def test_random_reach_avoid_reaches_round_every_obstacle():
    """``avoid``: the issue asks ≥ 95 % (reference 80–90 %); 10 trials in 200 steps must all succeed (reach
    within 7.5 and never touch the obstacle). Seeds 0, 1, 2 with 20 trials in 600 steps: 100 % each."""
    metrics = run_metrics("random_reach", mode="avoid", batch_size=10, steps=200)
    assert metrics["success_rate"] >= 0.95 and metrics["collisions"] == 0, metrics


def test_random_scenes_geometry():
    """Targets are reachable hand positions; an ``avoid`` obstacle sits on the hand–target segment;
    a ``moving`` target bounces in a box around its start."""
    import torch

    from models.random_reach import random_scenes

    cfg = resolve_config("random_reach", {"mode": "avoid", "batch_size": 6, "obstacle_fraction": 0.25})
    (target,), (obstacle,) = random_scenes(cfg)
    goal, centre = torch.tensor(target["start"]), torch.tensor(obstacle["start"])
    assert goal.shape == (6, 2) and bool((goal.norm(dim=-1) <= sum(cfg.body.lengths) + 1e-9).all())
    hand0 = torch.tensor([0.0, sum(cfg.body.lengths)])  # init_deg [90, 0, 0, 0]: the arm points up
    torch.testing.assert_close(centre, hand0 + 0.25 * (goal - hand0))
    # redrawn where the obstacle would touch the upright start arm, the segment x = 0, 0 ≤ y ≤ 500
    gap = torch.stack([centre[:, 0], centre[:, 1] - centre[:, 1].clamp(0, sum(cfg.body.lengths))], -1).norm(dim=-1)
    assert bool((gap > cfg.obstacle_radius).all()), gap
    cfg = resolve_config("random_reach", {"mode": "moving", "batch_size": 4})
    (target,), _ = random_scenes(cfg)
    box, start = torch.tensor(target["bounds"]), torch.tensor(target["start"])
    torch.testing.assert_close(box, torch.cat([start - cfg.target_box, start + cfg.target_box], -1))
    speed = torch.tensor(target["velocity"]).norm(dim=-1)
    torch.testing.assert_close(speed, torch.full((4,), cfg.target_speed, dtype=speed.dtype))


def test_every_task_has_a_config_and_smoke_runs():
    tasks = list_tasks()
    assert {"reach", "track", "affordances"} <= set(tasks)
    for name in tasks:
        assert get_task(name).config_file() is not None, name
        if get_task(name).trains or get_task(name).loops:  # epochs, or their own loop (tests/test_general_control.py)
            continue
        metrics = run_metrics(name, steps=3, batch_size=2)
        assert metrics, name


def test_every_training_task_smoke_runs(tmp_path):
    for name in list_tasks():
        cls = get_task(name)
        if cls.trains:
            metrics = cls(resolve_config(name, {"epochs": 1})).train(tmp_path / name, progress=False)
            assert metrics["epochs"] == 1, name


def test_deep_reach_is_sooner_and_closer_than_the_reference():
    m = run_metrics("deep_reach", steps=600)
    assert 0 <= m["steps_to_reach"] < 628 and m["final_error"] < 5.0, m


def test_kinematic_tree_has_all_four_tips_within_reach_in_160_steps():
    """The default tier's short check: every tip within 15 of its target by step 160 (reference: 4608)."""
    m = run_metrics("kinematic_tree", steps=160)
    assert m["reached_fraction"] == 1.0 and 0 <= m["steps_to_reach"] < 160, m


@pytest.mark.slow
def test_kinematic_tree_reaches_four_targets_with_four_tips():
    m = run_metrics("kinematic_tree", steps=400)
    assert 0 <= m["steps_to_reach"] < 4608 and max(m["final_errors"]) < 15.0, m


@pytest.mark.slow
def test_human_body_reaches_three_targets_without_touching_the_ball():
    m = run_metrics("human_body")
    assert 0 <= m["steps_to_reach"] < 3225 and max(m["final_errors"]) < 15.0 and m["min_clearance"] > 0, m


@pytest.mark.slow
def test_human_body_touches_the_ball_without_the_repulsion():
    """The ball's sweep does reach the body: without the repulsion it overlaps the spine."""
    m = run_metrics("human_body", repulsion={"gain": 0.0})
    assert m["min_clearance"] < 0, m


@pytest.mark.slow
def test_keep_orientation_reaches_with_the_hand_level():
    m = run_metrics("keep_orientation")
    assert m["final_error"] < 5.0 and m["max_orientation_error_deg"] < 2.0, m


def test_keep_orientation_reaches_in_320_steps_with_the_hand_level():
    """The default tier's short check of the same targets on a shorter run."""
    m = run_metrics("keep_orientation", steps=320)
    assert m["final_error"] < 5.0 and m["max_orientation_error_deg"] < 2.0, m


@pytest.mark.slow
@pytest.mark.parametrize("task", ["linear_motion", "circular_motion"])
def test_hand_follows_the_path(task):
    m = run_metrics(task)
    assert m["rms_path_error_rel"] < 0.02, m
    assert m["path_travelled"] > 0.85 * m["path_travelled_target"], m  # at the commanded speed, less the start


def test_two_agents_pursue_their_goals_and_track_each_other():
    """Both hands come at least twice as close to their goals as they started; each agent's belief of the
    other's links (exteroception only) stays within 20 of the real ones on average."""
    job, data = run_task("two_agents", steps=400)
    m = job.metrics(data)
    dist_a, dist_b = job._distances(data["info/ends"][:1])
    assert m["min_dist_a"] < 0.5 * float(dist_a[0, 0]) and m["min_dist_b"] < 0.5 * float(dist_b[0, 0]), m
    assert m["belief_of_other_error_a"] < 20 and m["belief_of_other_error_b"] < 20, m
    # the paper's behaviour: b first stretches toward a's hand, then retracts to touch it near its own elbow
    assert 0 < m["reach_b_max_step"] < 100 and m["retraction_b"] > 0.4, m


def test_agent_group_drives_each_members_joints_only():
    from pcaif import AgentGroup

    job = get_task("two_agents")(resolve_config("two_agents", {"steps": 5}))
    group, plant = job.build()
    obs = plant.reset(0)
    for _ in range(3):
        out = group.step(obs)
        obs, _ = plant.step(out.action)
    mount = len(job.cfg.lengths_a)
    assert out.action.shape == (1, mount + 1 + len(job.cfg.lengths_b)) and out.action[0, mount] == 0
    assert torch.count_nonzero(out.action[0, :mount]) > 0 and torch.count_nonzero(out.action[0, mount + 1 :]) > 0
    assert set(out.terms) == {
        f"{p}_{u}/{t}"
        for p in "ab"
        for u, t in [
            ("intrinsic", "lik_proprio"),
            ("extrinsic", "prior_x"),
            ("extrinsic", "lik_vision"),
            ("extrinsic", "dynamics"),
        ]
    }
    a, b = group.agents["a"], group.agents["b"]
    with pytest.raises(ValueError, match="unit names must differ"):
        AgentGroup({"a": (a, lambda o: o, range(5)), "c": (a, lambda o: o, range(5))}, action_dim=9)
    with pytest.raises(ValueError, match="member 'b' drives 4 joints but its action map has size 3"):
        AgentGroup({"b": (b, lambda o: o, [0, 1, 2, 3])}, action_dim=9)


def test_agent_group_passes_its_members_categorical_beliefs_to_the_record():
    """A member with categorical beliefs (here a stand-in for a hybrid agent's ``categorical()``) is recorded under
    ``categorical/<member>/<name>``; a member without any adds nothing."""
    from pcaif.rollout import Recorder, rollout

    job = get_task("two_agents")(resolve_config("two_agents", {"steps": 3}))
    group, plant = job.build()
    seen = []

    def categorical():
        seen.append(torch.softmax(torch.randn(group.batch_size, 3), -1))
        return {"goal": seen[-1]}

    group.agents["a"].categorical = categorical
    assert set(group.categorical()) == {"a/goal"}
    seen.clear()
    recorder = Recorder()
    rollout(group, plant, 3, seed=0, callbacks=[recorder], progress=False)
    assert torch.equal(recorder.data["categorical/a/goal"], torch.stack(seen))
    assert not any(key.startswith("categorical/b/") for key in recorder.data)


def test_agent_group_checkpoint_resumes_exactly():
    """A group's state dict holds every member's beliefs and actions: a fresh group loaded from it steps alike."""
    job = get_task("two_agents")(resolve_config("two_agents", {"steps": 5}))
    group, plant = job.build()
    obs = plant.reset(0)
    for _ in range(4):
        obs, _ = plant.step(group.step(obs).action)
    fresh, _ = job.build()
    fresh.load_state_dict(group.state_dict())
    torch.testing.assert_close(fresh.step(obs).action, group.step(obs).action, rtol=0, atol=0)
