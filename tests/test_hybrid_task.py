"""The ``dynamic_inference`` task: its metric definition, and its target on short seeded runs.

Target (the issue): ``accuracy`` ≥ 90 % of the windows after the first (the reference code has the model
comparison disabled, DESIGN.md §5). The metric itself is checked on hand-made records.
"""

from __future__ import annotations

import pytest
import torch

from pcaif.runner import resolve_config
from pcaif.tasks import get_task
from tests.common import run_task


def run(**overrides):
    return run_task("dynamic_inference", **overrides)


def test_accuracy_of_a_seeded_run_meets_the_target():
    job, data = run()
    m = job.metrics(data)
    assert m["windows"] == 19 and m["accuracy"] >= 0.9
    truth = job.windows(data)["truth"]
    assert set(truth.unique().tolist()) == {0, 1}  # both objects are followed in the scored windows


@pytest.mark.parametrize("seed", [1, 2])
def test_accuracy_with_noise_and_jittered_objects(seed):
    job, data = run(seed=seed, batch_size=4, start_jitter=20.0, proprio={"noise_deg": 1.0}, noise_visual=5.0)
    assert job.metrics(data)["accuracy"] >= 0.9


def test_metric_counts_windows_by_the_observed_motion():
    """Hand-made record: T = 3, 4 windows; the first is not scored; labels are the followed object of
    the plant step before each agent step, by majority over the window."""
    cfg = resolve_config("dynamic_inference", {"window": 3, "steps": 12})
    job = get_task("dynamic_inference")(cfg)
    followed = torch.tensor([0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 0, 0], dtype=torch.float64)  # plant steps
    # observed at agent steps: [0,0,0 | 0,0,0 | 1,1,1 | 1,1,0] -> windows 2..4 labelled 0, 1, 1 (the last mixed)
    v_ball = torch.tensor([0.5] * 3 + [0.9] * 3 + [0.2] * 3 + [0.6] * 3, dtype=torch.float64)
    probs = torch.stack([v_ball, 1 - v_ball], -1).view(12, 1, 1, 2)  # (T, B, Kv, M)
    data = {"mu_v/arm": probs, "info/followed": followed.view(12, 1, 1)}
    m = job.metrics(data)
    assert m["windows"] == 3
    assert m["accuracy"] == pytest.approx(2 / 3)  # the last window says ball, the truth is square
    assert m["accuracy_unmixed"] == pytest.approx(1.0)
    assert m["mean_confidence"] == pytest.approx((0.9 + 0.8 + 0.4) / 3)
