"""Every task meets its targets in a short seeded run (the issue's table), and every config smoke-runs.

Targets (reference code figures from DESIGN.md §5 in brackets):

* reach: within 1° by step 57 and a final error ≤ 0.002° [57 steps, 0.002°];
* track: mean lag over the second half < 3° [9.3°];
* affordances: ball touched (< 40) within 100 steps [~93] and the hand within 20 of the square over
  the last 50 steps [~51].
"""

from __future__ import annotations

import pytest

from pcaif.config import config_dir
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


def test_every_task_has_a_config_and_smoke_runs():
    tasks = list_tasks()
    assert {"reach", "track", "affordances"} <= set(tasks)
    for name in tasks:
        assert (config_dir() / f"{name}.yaml").exists(), name
        if get_task(name).trains:  # training jobs count epochs, not steps
            continue
        metrics = run_metrics(name, steps=3, batch_size=2)
        assert metrics, name


def test_every_training_task_smoke_runs(tmp_path):
    for name in list_tasks():
        cls = get_task(name)
        if cls.trains:
            metrics = cls(resolve_config(name, {"epochs": 1})).train(tmp_path / name, progress=False)
            assert metrics["epochs"] == 1, name
