"""The general-control tasks on their metrics: one recipe on random bodies (``random_bodies``), and Gymnasium's
MuJoCo Reacher (``reacher``) beside two peers on the same episodes, a classical IK + PD controller and doing
nothing.

The default tier smoke-runs both on a few bodies/episodes; the slow tier checks the issue's goals on seeds
that were never used to tune the recipe (100 and up): random bodies, the reacher's return against its goal
and against the IK + PD baseline on the same episodes, and the learned lengths with their return.
"""

from __future__ import annotations

import pytest

from pcaif.runner import resolve_config
from pcaif.runner import run_task as run_job
from pcaif.tasks import get_task


def _bodies(tmp_path, **overrides) -> dict:
    cfg = resolve_config("random_bodies", overrides)
    metrics, files = get_task("random_bodies")(cfg).run(tmp_path, progress=False)
    assert [f.name for f in files] == ["bodies.json"]
    return metrics


def test_random_bodies_smoke_runs_and_writes_its_metrics(tmp_path):
    metrics = run_job("random_bodies", overrides={"bodies": 2, "steps": 5}, out=tmp_path / "run", progress=False)
    assert metrics["bodies"] == 2 and 0.0 <= metrics["success_rate"] <= 1.0
    assert (tmp_path / "run" / "metrics.json").is_file() and (tmp_path / "run" / "bodies.json").is_file()


@pytest.mark.slow
@pytest.mark.parametrize("torque, goal", [(False, 0.95), (True, 0.90)], ids=["velocity", "torque"])
def test_random_bodies_reach_with_the_default_recipe(tmp_path, torque, goal):
    m = _bodies(tmp_path, seed=100, bodies=20, torque=torque)
    assert m["success_rate"] >= goal, m


def _zero_action_return(seeds) -> float:
    import numpy as np

    from models.reacher.baseline import run_episodes

    return run_episodes(lambda obs: np.zeros((obs.shape[0], 2)), seeds)["mean_return"]


def test_reacher_smoke_runs_beside_its_baseline():
    pytest.importorskip("gymnasium")
    pytest.importorskip("mujoco")
    from tests.common import run_task

    job, data = run_task("reacher", batch_size=3, seed=100)
    m = job.metrics(data)
    assert set(m) >= {"mean_return", "baseline_mean_return", "mean_final_distance"}
    assert m["mean_return"] > _zero_action_return(range(100, 103)), m


REACHER_GOAL = -3.45  #: the issue's goal for reacher's mean return (TD3 after 1e6 steps: about -3.6)
LEARNED_GOAL = -3.6  #: the issue's goal for the return with learned link lengths
TARGET_RADIUS = 0.009  #: the target sphere's radius in reacher.xml (m)


@pytest.mark.slow
def test_reacher_meets_its_goal_and_the_baseline_on_unseen_episodes():
    """Episodes 100-149 (half of the report episodes; tuned on 0-9): the agent and the IK + PD controller on
    the same episodes."""
    pytest.importorskip("gymnasium")
    pytest.importorskip("mujoco")
    from tests.common import run_task

    job, data = run_task("reacher", batch_size=50, seed=100)
    m = job.metrics(data)
    assert m["mean_return"] >= REACHER_GOAL, m
    assert m["mean_return"] >= m["baseline_mean_return"], m


@pytest.mark.slow
def test_reacher_meets_its_goal_with_learned_lengths_and_ends_on_the_target():
    pytest.importorskip("gymnasium")
    pytest.importorskip("mujoco")
    from tests.common import run_task

    job, data = run_task("reacher", batch_size=20, seed=100, learn_kinematics=True)
    m = job.metrics(data)
    assert m["length_error_rel_max"] <= 0.02, m  # the goal for the learned lengths
    assert m["mean_return"] >= LEARNED_GOAL, m
    # the fingertip ends inside the target: the arm does not stall short of its posture (a first-order intention did)
    assert m["mean_final_distance"] < TARGET_RADIUS, m
