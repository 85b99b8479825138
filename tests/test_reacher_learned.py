"""Learned kinematics for Reacher-v5 (``models/reacher/learned.py``, issue item 7).

Oracles: MuJoCo's model of the arm (its link lengths and forward kinematics, read by ``body_from_mujoco``),
and the ``learn_kinematics`` job run through ``pcaif train`` on the same dataset.
"""

from __future__ import annotations

import json

import pytest
import torch

pytest.importorskip("gymnasium")
pytest.importorskip("mujoco")

from models.reacher.learned import (  # noqa: E402
    ACTION_HOLD,
    INIT_LENGTHS,
    TRAINING,
    collect_random_actions,
    learn_lengths,
    reacher_lengths,
    save_dataset,
)
from pcaif.cli import main  # noqa: E402
from train.learn_kinematics import load_dataset  # noqa: E402

NUM_ENVS = 10
EPISODE = 50  #: Reacher-v5's time limit


@pytest.fixture(scope="module")
def data():
    return collect_random_actions(1000, seed=0, num_envs=NUM_ENVS)


@pytest.fixture(scope="module")
def truth():
    return reacher_lengths()


@pytest.fixture(scope="module")
def learned(data, truth):
    return learn_lengths(data, true_lengths=truth)


def test_mujoco_lengths_are_reachers(truth):
    torch.testing.assert_close(torch.tensor(truth, dtype=torch.float64), torch.tensor([0.1, 0.11], dtype=torch.float64))


def test_collection_shapes_and_actions(data):
    assert {k: tuple(v.shape) for k, v in data.items()} == {"angles": (1000, 2), "fingertip": (1000, 2), "actions": (1000, 2)}
    assert all(torch.isfinite(v).all() for v in data.values())
    actions = data["actions"].reshape(-1, NUM_ENVS, 2)  # (T, B, 2)
    assert actions.abs().max() <= 1
    held = actions.reshape(-1, ACTION_HOLD, NUM_ENVS, 2)
    assert torch.equal(held, held[:, :1].expand_as(held))  # one action a block
    assert not torch.equal(held[0, 0], held[1, 0])


def test_angles_are_unwrapped_within_episodes(data):
    angles = data["angles"].reshape(-1, NUM_ENVS, 2)  # (T, B, 2)
    steps = (angles[1:] - angles[:-1]).abs()  # (T - 1, B, 2)
    within = torch.ones(steps.shape[0], dtype=torch.bool)
    first = torch.arange(EPISODE - 1, angles.shape[0], EPISODE)  # rows after the step that ends an episode: the next one's first
    within[first - 1] = False
    assert steps[within].max() < torch.pi
    assert angles[:, :, 0].abs().max() > torch.pi  # the base joint turns past ±π and keeps counting


def test_fingertip_is_mujocos_forward_kinematics_of_the_angles(data):
    """Up to the samples at the elbow's joint limit, where MuJoCo reports the fingertip off the angles' kinematics."""
    import gymnasium

    from pcaif.bodies.mujoco import body_from_mujoco

    env = gymnasium.make("Reacher-v5")
    body = body_from_mujoco(env.unwrapped.model, tip="fingertip")
    env.close()
    error = (body.ends(data["angles"].double())[:, -1] - data["fingertip"].double()).norm(dim=-1)  # (N,) m
    assert torch.quantile(error, 0.8) < 1e-5
    assert error.max() < 0.02


def test_collection_is_seeded():
    a, b, c = (collect_random_actions(100, seed=s, num_envs=NUM_ENVS) for s in (3, 3, 4))
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not torch.equal(a["actions"], c["actions"]) and not torch.equal(a["fingertip"], c["fingertip"])


@pytest.mark.parametrize("kwargs", [{"steps": 15}, {"steps": 0}, {"hold": 0}])
def test_bad_collection_arguments(kwargs):
    with pytest.raises(ValueError, match="collect_random_actions"):
        collect_random_actions(**{"num_envs": NUM_ENVS, **kwargs})


def test_learns_mujocos_lengths_within_2_percent_from_1000_random_action_steps(learned, truth):
    lengths, report = learned
    assert max(abs(a - b) / b for a, b in zip(INIT_LENGTHS, truth, strict=True)) > 0.4  # the guess starts wrong
    assert report["length_error_rel_max"] <= 0.02
    torch.testing.assert_close(lengths.double(), torch.tensor(truth, dtype=torch.float64), rtol=0.02, atol=0)
    assert report["free_energy_final"] < report["free_energy_first"]
    assert report["samples"] == 1000 and report["true_lengths"] == pytest.approx(truth)


def test_pcaif_train_on_the_saved_dataset_learns_the_same_lengths(data, learned, tmp_path):
    """The dataset written for the ``learn_kinematics`` job (elbow NaN), trained by ``pcaif train``."""
    save_dataset(tmp_path / "reacher.npz", data)
    angles, positions = load_dataset(tmp_path / "reacher.npz")
    assert torch.equal(angles, data["angles"]) and torch.equal(positions[:, 1], data["fingertip"])
    assert positions[:, 0].isnan().all()
    sets = [f"{k}={v}" for k, v in {**TRAINING, "data": tmp_path / "reacher.npz", "init_lengths": list(INIT_LENGTHS)}.items()]
    argv = ["train", "configs/learn_kinematics.yaml", "--out", str(tmp_path / "out"), "--no-progress"]
    assert main([*argv, *(a for s in sets for a in ("--set", s))]) == 0
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["lengths"] == pytest.approx(learned[1]["lengths"], rel=1e-5)
