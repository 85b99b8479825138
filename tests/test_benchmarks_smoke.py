"""Smoke runs of ``benchmarks/soak.py``, ``benchmarks/settings_count.py``, ``benchmarks/run_times.py`` and
``benchmarks/ie_defaults.py`` with tiny arguments, into a temporary folder."""

from __future__ import annotations

import importlib
import json
import math
import shutil
import subprocess
from pathlib import Path

import pytest

from pcaif.config import to_dict
from pcaif.runner import resolve_config

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


@pytest.fixture
def bench(monkeypatch, tmp_path):
    """Import a benchmark script by name, with its results written under ``tmp_path``."""
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    results = importlib.import_module("_results")
    monkeypatch.setattr(results, "RESULTS", tmp_path)
    return importlib.import_module


def test_soak_writes_a_row_per_task(bench, tmp_path):
    soak = bench("soak")
    assert soak.main(["--tasks", "reach,learn_kinematics", "--steps", "20", "--every", "5"]) == 0
    record = json.loads((tmp_path / "soak.json").read_text())
    assert {"command", "machine", "torch", "threads", "date", "rows"} <= record.keys()
    reach, learn = record["rows"]
    assert reach["task"] == "reach" and reach["status"] == "ok" and reach["steps"] == 20 and reach["failed_step"] is None
    assert reach["belief_start"] == pytest.approx(math.radians(40.0))  # reach's belief starts at -40°
    assert reach["belief_mid_step"] == 10 and reach["belief_end_step"] == 19
    assert reach["belief_max"] >= max(reach["belief_start"], reach["belief_mid"], reach["belief_end"])
    assert {"free_energy_final", "belief_max_unit", "ms_per_step", "revision"} <= reach.keys()
    assert learn["status"] == "skipped" and "own loop" in learn["note"]


def test_soak_reports_the_step_a_run_diverged_at(bench):
    """``dt`` 3 (ten times reach's) makes the reflex arc blow up within a few dozen steps."""
    row = bench("soak").soak("reach", 200, 0, 10, {"integrator.dt": 3.0})
    assert row["status"] == "diverged" and 0 < row["failed_step"] < 200
    assert row["belief_end_step"] == row["failed_step"] - 1
    assert f"step {row['failed_step']}" in row["error"]


def test_ie_defaults_runs_each_variant_and_merges_by_task_seed_variant(bench, tmp_path):
    ie = bench("ie_defaults")
    ie.main(["--tasks", "deep_reach", "--seeds", "0", "--steps", "3"])
    ie.main(["--tasks", "deep_reach", "--seeds", "1", "--variants", "now", "--steps", "3", "--merge"])
    rows = json.loads((tmp_path / "ie_defaults.json").read_text())["rows"]
    assert [(r["seed"], r["variant"]) for r in rows] == [(0, "before"), (0, "now"), (1, "now")]
    assert rows[0]["substeps"] == 1 and rows[1]["substeps"] >= 1  # before: as given; now: the curvature's
    assert all(r["command"].startswith("python benchmarks/ie_defaults.py") for r in rows)


def test_leaf_keys_are_dotted_and_lists_are_values(bench):
    settings = bench("settings_count")
    assert settings.leaf_keys({"a": {"b": 1, "c": [{"x": 1}]}, "d": 2, "e": {}}) == ["a.b", "a.c", "d", "e"]
    assert settings.merge({"a": {"b": 1}}, {"a": {"c": 2}, "d": {"e": 3}}) == {"a": {"b": 1, "c": 2}, "d": {"e": 3}}


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_settings_count_writes_a_row_per_task(bench, tmp_path):
    if subprocess.run(["git", "rev-parse", "HEAD"], cwd=BENCHMARKS, capture_output=True).returncode != 0:
        pytest.skip("not a git checkout")
    settings = bench("settings_count")
    assert settings.main(["--tasks", "reach_avoid"]) == 0
    record = json.loads((tmp_path / "settings_count.json").read_text())
    assert {"command", "date", "rows"} <= record.keys()
    (row,) = record["rows"]
    assert row["task"] == "reach_avoid" and row["now"] == len(row["keys_now"])
    assert row["now"] <= row["now_from_presets"] + row["now_from_yaml"] + row["now_from_defaults"] + row["now_from_class"]
    assert row["before_from_class"] >= 5  # 2bd5b57's ReachAvoidConfig set length_unit, substeps, pi_extrinsic, plan_* there
    assert "task" not in row["keys_now"] and "presets" not in row["keys_now"]
    tree = to_dict(resolve_config("reach_avoid"))
    for key in row["keys_now"]:  # every counted setting is a key of the task's config tree
        node = tree
        for part in key.split("."):
            node = node[part]


def test_run_times_writes_a_row_per_task_with_the_load(bench, tmp_path):
    assert bench("run_times").main(["--tasks", "reach", "--note", "a test"]) == 0
    record = json.loads((tmp_path / "run_times.json").read_text())
    assert record["note"] == "a test" and "load average" in record["uptime_before"] + record["uptime_after"]
    (row,) = record["rows"]
    assert row["task"] == "reach" and row["steps"] == resolve_config("reach").steps and "error" not in row
    assert 0 < row["wall_s"] <= row["command_s"] and len(row["load_before"]) == len(row["load_after"]) == 3


def test_run_times_merge_keeps_the_other_tasks_rows_with_their_command(bench, tmp_path, monkeypatch):
    run_times = bench("run_times")
    monkeypatch.setattr(run_times, "time_task", lambda task: {"task": task, "command_s": 1.0})
    assert run_times.main(["--tasks", "tmaze", "reach"]) == 0
    first = json.loads((tmp_path / "run_times.json").read_text())
    assert run_times.main(["--tasks", "reach", "--merge"]) == 0
    rows = json.loads((tmp_path / "run_times.json").read_text())["rows"]
    assert [r["task"] for r in rows] == ["reach", "tmaze"] and "command" not in rows[0]
    assert rows[1]["command"] == first["command"] and rows[1]["uptime"] == [first["uptime_before"], first["uptime_after"]]


def test_hybrid_seeds_writes_a_row_per_task_and_seed_set(bench, tmp_path):
    hybrid = bench("hybrid_seeds")
    assert hybrid.main(["--tasks", "pick_and_place", "--steps", "3"]) == 0
    record = json.loads((tmp_path / "hybrid_seeds.json").read_text())
    assert [(r["task"], r["seeds"]) for r in record["rows"]] == [("pick_and_place", "0-9"), ("pick_and_place", "100-109")]
    assert all(len(r["steps_to_pick"]) == 10 for r in record["rows"])


def test_hybrid_seeds_lags_give_every_stage_of_tool_use_per_scene(bench, tmp_path):
    hybrid = bench("hybrid_seeds")
    assert hybrid.main(["--tasks", "tool_use", "--steps", "3", "--lags", "--first-seeds", "0", "--results", "lags"]) == 0
    (row,) = json.loads((tmp_path / "lags.json").read_text())["rows"]
    assert row["seeds"] == "0-9" and len(row["stage_lags"]) == 5 and len(row["stage_motion"]) == 9
    assert all(len(v) == 10 for v in row["stage_motion"].values())
