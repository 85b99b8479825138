"""Learning limb lengths from data (issue table: ``length_error_rel_max`` < 0.01 from 2 000 samples).

Oracles: the generating lengths of the dataset, and its noise-free forward kinematics on fresh samples.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import torch

from pcaif.cli import main
from pcaif.runner import resolve_config
from train.learn_kinematics import generate_dataset, load_dataset, observed_links, save_npz, train


def test_recovers_lengths_from_2000_noisy_samples(tmp_path):
    cfg = resolve_config("learn_kinematics")
    assert cfg.samples == 2000
    metrics = train(cfg, tmp_path, progress=False)
    assert metrics["length_error_rel_max"] < 0.01
    assert metrics["free_energy_final"] < metrics["free_energy_first"]
    assert (tmp_path / "checkpoint.pt").exists() and any((tmp_path / "tb").iterdir())


@pytest.mark.slow
def test_full_weights_learn_encoder_offsets_that_lengths_cannot(tmp_path):
    """Joints read with offsets: only the full transformation fits; its lengths and predictions are right."""
    offsets = {"angle_offsets_deg": [10.0, -15.0, 20.0, 5.0]}
    lengths_only = train(resolve_config("learn_kinematics", offsets), tmp_path / "l", progress=False)
    weights = train(resolve_config("learn_kinematics", {**offsets, "learn_weights": True}), tmp_path / "w", progress=False)
    assert lengths_only["position_error_rel"] > 0.05  # the offsets really matter
    assert weights["position_error_rel"] < 0.01
    assert weights["length_error_rel_max"] < 0.01
    assert weights["free_energy_final"] < lengths_only["free_energy_final"]


def test_bad_offsets_are_rejected():
    with pytest.raises(ValueError, match="angle_offsets_deg has 2 entries for 4 links"):
        resolve_config("learn_kinematics", {"angle_offsets_deg": [1.0, 2.0]})


def test_a_tiny_dataset_lowers_free_energy_and_error(tmp_path):
    cfg = resolve_config("learn_kinematics", {"samples": 100, "minibatch": 50, "epochs": 3})
    metrics = train(cfg, tmp_path, progress=False)
    assert metrics["free_energy_final"] < metrics["free_energy_first"]
    assert metrics["length_error_rel_max"] < metrics["length_error_rel_max_first"]


def test_npz_and_csv_datasets_round_trip(tmp_path):
    cfg = resolve_config("learn_kinematics", {"samples": 7})
    angles, positions = generate_dataset(cfg, torch.Generator().manual_seed(0))
    save_npz(tmp_path / "d.npz", angles, positions)
    a, p = load_dataset(tmp_path / "d.npz")
    assert torch.equal(a, angles) and torch.equal(p, positions)
    links = angles.shape[1]
    with (tmp_path / "d.csv").open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow([f"theta_{j}" for j in range(links)] + [c for j in range(links) for c in (f"x_{j}", f"y_{j}")])
        for row_a, row_p in zip(angles.tolist(), positions.tolist(), strict=True):
            writer.writerow(row_a + [v for xy in row_p for v in xy])
    a, p = load_dataset(tmp_path / "d.csv")
    torch.testing.assert_close(a, angles)
    torch.testing.assert_close(p, positions)


def test_bad_dataset_files(tmp_path):
    np.savez(tmp_path / "bad.npz", angles=np.zeros((3, 4)))
    with pytest.raises(ValueError, match=r"missing arrays \['positions'\]"):
        load_dataset(tmp_path / "bad.npz")
    with pytest.raises(ValueError, match="expected a .npz or .csv file"):
        load_dataset(tmp_path / "x.txt")


def test_link_ends_not_observed_are_inferred_through_the_chain(tmp_path):
    """Only the hand is seen (the other link ends NaN, as Gymnasium's Reacher gives them): the lengths are still recovered."""
    cfg = resolve_config("learn_kinematics", {"samples": 1000})
    angles, positions = generate_dataset(cfg, torch.Generator().manual_seed(0))
    positions[:, :-1] = float("nan")
    save_npz(tmp_path / "hand.npz", angles, positions)
    metrics = train(resolve_config("learn_kinematics", {"data": str(tmp_path / "hand.npz")}), tmp_path / "out", progress=False)
    truth = torch.tensor(cfg.true_lengths)
    assert ((torch.tensor(metrics["lengths"]) - truth).abs() / truth).max() < 0.02
    assert metrics["free_energy_final"] < metrics["free_energy_first"]


def test_a_csv_without_a_link_ends_columns_has_it_unobserved(tmp_path):
    path = tmp_path / "tip.csv"
    path.write_text("theta_0,theta_1,x_1,y_1\n0.1,0.2,3.0,4.0\n0.3,0.4,5.0,6.0\n")
    angles, positions = load_dataset(path)
    assert angles.shape == (2, 2) and positions[:, 0].isnan().all()
    torch.testing.assert_close(positions[:, 1], torch.tensor([[3.0, 4.0], [5.0, 6.0]]))
    assert observed_links(positions) == [1]


def test_partly_observed_link_ends_and_mismatched_init_lengths_are_refused(tmp_path):
    positions = torch.ones(5, 3, 2)
    positions[2, 1, 0] = float("nan")
    with pytest.raises(ValueError, match=r"link ends \[1\] are observed in some samples only"):
        observed_links(positions)
    with pytest.raises(ValueError, match="no link end is observed"):
        observed_links(torch.full((5, 3, 2), float("nan")))
    cfg = resolve_config("learn_kinematics", {"samples": 10})
    save_npz(tmp_path / "d.npz", *generate_dataset(cfg, torch.Generator().manual_seed(0)))
    cfg = resolve_config("learn_kinematics", {"data": str(tmp_path / "d.npz"), "init_lengths": [1.0, 2.0]})
    with pytest.raises(ValueError, match="init_lengths has 2 entries for the 4 links of the data"):
        train(cfg, tmp_path / "out", progress=False)


def test_pcaif_train_from_a_config_file_with_a_loaded_dataset(tmp_path):
    cfg = resolve_config("learn_kinematics", {"samples": 60})
    angles, positions = generate_dataset(cfg, torch.Generator().manual_seed(1))
    save_npz(tmp_path / "data.npz", angles, positions)
    config = tmp_path / "job.yaml"
    config.write_text(f"task: learn_kinematics\ndata: {tmp_path / 'data.npz'}\nepochs: 2\nminibatch: 30\n")
    assert main(["train", str(config), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["samples"] == 60 and "length_error_rel_max" not in metrics  # no ground truth for loaded data
    assert {"task", "seed", "steps", "batch_size", "wall_s", "ms_per_step", "free_energy_final", "files"} <= set(metrics)
    assert main(["train", str(config), "--set", "nope=1"]) == 2


def test_resume_continues_exactly(tmp_path):
    """Two epochs, a checkpoint, two more epochs equal four epochs in one go."""
    base = {"samples": 120, "minibatch": 40, "checkpoint_every": 2}
    straight = train(resolve_config("learn_kinematics", {**base, "epochs": 4}), tmp_path / "a", progress=False)
    train(resolve_config("learn_kinematics", {**base, "epochs": 2}), tmp_path / "b", progress=False)
    resumed = train(
        resolve_config("learn_kinematics", {**base, "epochs": 4, "resume": str(tmp_path / "b" / "checkpoint.pt")}),
        tmp_path / "c",
        progress=False,
    )
    assert resumed["lengths"] == straight["lengths"]
