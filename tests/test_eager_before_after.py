"""Smoke run of ``benchmarks/eager_before_after.py``'s timing of one revision's rows, in this process, with a few steps."""

from __future__ import annotations

import math

# the smoke tests' fixture (each script imported with its results under tmp_path); pytest passes it by name
from tests.test_benchmarks_smoke import bench  # noqa: F401


def test_a_round_times_every_part_by_both_clocks(bench):  # noqa: F811
    script, bc = bench("eager_before_after"), bench("bench_cycle")
    agent, plant, _ = bc.build(bc.ROWS["reach"], 1, False)
    figures = script.time_round(bc, agent, plant, 3)
    assert set(figures) == {f"{part}_{clock}" for part in ("update", "step", "cycle") for clock in ("ms", "cpu_ms")}
    assert all(math.isfinite(v) and v > 0 for v in figures.values()), figures
