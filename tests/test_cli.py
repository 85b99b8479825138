"""The run contract (DESIGN.md §4): commands, output files, metrics keys, config errors."""

from __future__ import annotations

import json

import yaml
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from pcaif.cli import main

REQUIRED = {"task", "seed", "steps", "wall_s", "ms_per_step", "free_energy_final"}


def test_list(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "affordances" in out and "reach" in out and "track" in out


def test_run_writes_the_contract(tmp_path):
    out = tmp_path / "run"
    assert (
        main(["run", "reach", "--steps", "12", "--seed", "3", "--out", str(out), "--set", "rho_deg=90", "--gif", "--no-progress"])
        == 0
    )
    cfg = yaml.safe_load((out / "config.yaml").read_text())
    assert cfg["task"] == "reach" and cfg["steps"] == 12 and cfg["seed"] == 3 and cfg["rho_deg"] == 90.0
    metrics = json.loads((out / "metrics.json").read_text())
    assert REQUIRED | {"final_error_deg", "steps_to_1deg"} <= set(metrics)
    assert metrics["steps"] == 12 and metrics["seed"] == 3
    assert (out / "reach.png").stat().st_size > 0 and (out / "reach.gif").stat().st_size > 0
    events = EventAccumulator(str(out / "tb"))
    events.Reload()
    tags = set(events.Tags()["scalars"])
    assert {"free_energy/total", "energy/arm/dynamics", "energy/arm/lik_proprio", "action/norm", "metric/error_deg"} <= tags
    assert len(events.Scalars("free_energy/total")) == 12


def test_default_task_is_affordances_and_logs_causes(tmp_path):
    assert main(["run", "--steps", "5", "--out", str(tmp_path), "--no-progress"]) == 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["task"] == "affordances"
    events = EventAccumulator(str(tmp_path / "tb"))
    events.Reload()
    tags = set(events.Tags()["scalars"])
    assert {"cause/arm/0", "cause/arm/1", "energy/arm/prior_v", "energy/touch/dynamics", "metric/hand_square_dist"} <= tags


def test_unknown_set_key_is_an_error_listing_valid_keys(tmp_path, capsys):
    assert main(["run", "reach", "--out", str(tmp_path), "--set", "nope=1"]) == 2
    err = capsys.readouterr().err
    assert "unknown key 'nope'" in err and "rho_deg" in err
    assert not (tmp_path / "metrics.json").exists()


def test_set_addresses_the_config_tree(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["run", "reach", "--steps", "3", "--out", str(out), "--no-progress", "--set", "proprio.pi=2.0", "--set", "integrator.dt=0.2"]
    assert main(args) == 0
    cfg = yaml.safe_load((out / "config.yaml").read_text())
    assert cfg["proprio"]["pi"] == 2.0 and cfg["integrator"]["dt"] == 0.2 and cfg["proprio"]["pi_vel"] == 0.5  # the rest stays
    assert main(["run", "reach", "--out", str(tmp_path / "bad"), "--set", "proprio.pii=1"]) == 2
    err = capsys.readouterr().err
    assert "unknown key 'proprio.pii'; valid keys under 'proprio': pi, pi_vel, dt_action, noise_deg" in err
