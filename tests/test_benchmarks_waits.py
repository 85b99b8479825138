"""Smoke runs of ``benchmarks/first_step.py``, ``benchmarks/random_reach_integrators.py`` and
``benchmarks/planner_before_after.py`` with tiny arguments, into a temporary folder."""

from __future__ import annotations

import json
import subprocess

import pytest

# the smoke tests' fixture (each script imported with its results under tmp_path); pytest passes it by name
from tests.test_benchmarks_smoke import BENCHMARKS, bench  # noqa: F401


def test_first_step_times_a_task_and_parses_its_runs(bench, tmp_path):  # noqa: F811
    first_step = bench("first_step")
    assert first_step.parse_sets(["a:b=1,c=x", "a:b=2"]) == {"a": [{"b": 1, "c": "x"}, {"b": 2}]}
    with pytest.raises(SystemExit, match="task:key=value"):
        first_step.parse_sets(["a:b"])
    assert first_step.main(["--tasks", "reach"]) == 0
    (row,) = json.loads((tmp_path / "first_step.json").read_text())["rows"]
    assert row["task"] == "reach" and "error" not in row, row
    assert 0 <= row["build_s"] <= row["first_step_s"] and len(row["load_before"]) == 3


def test_random_reach_integrators_writes_a_row_a_run_and_merges(bench, tmp_path):  # noqa: F811
    script = bench("random_reach_integrators")
    assert script.main(["--seeds", "0", "--modes", "moving", "--steps", "3", "--settings", "euler16"]) == 0
    assert script.main(["--seeds", "0", "--modes", "static", "--steps", "3", "--settings", "implicit_h4", "--merge"]) == 0
    rows = json.loads((tmp_path / "random_reach_integrators.json").read_text())["rows"]
    assert [(r["mode"], r["setting"]) for r in rows] == [("moving", "euler16"), ("static", "implicit_h4")]
    assert "command" in rows[0] and "command" not in rows[1]  # the kept row carries its own run's command
    assert 0 <= rows[1]["success_rate"] <= 1 and rows[1]["ms_per_step"] > 0


def test_planner_before_after_plans_the_same_as_the_base(bench, tmp_path):  # noqa: F811
    """Against the revision this round started from, whose planner is the same algorithm when the current one
    descends every restart (``--no-prune``): the same plan to rounding (the current one writes Adam out,
    computes the segments in closed form and the obstacle terms' graph only near the obstacles)."""
    root = BENCHMARKS.parent
    if subprocess.run(["git", "cat-file", "-e", "0ca53ca"], cwd=root, capture_output=True).returncode != 0:
        pytest.skip("the base revision is not in this checkout")
    script = bench("planner_before_after")
    assert script.main(["--base", "0ca53ca", "--set", "planner.iters=5", "--rounds", "1", "--no-prune"]) == 0
    base, current = json.loads((tmp_path / "planner_before_after.json").read_text())["rows"]
    assert (base["revision"], current["revision"]) == ("base", "current")
    assert current["energy"] == pytest.approx(base["energy"], rel=1e-9)
    assert current["clearance_min"] == pytest.approx(base["clearance_min"], rel=1e-9)
