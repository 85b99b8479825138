"""Smoke run of ``benchmarks/bench_cycle.py --quick``: it times the cycle and writes a results file of valid JSON."""

from __future__ import annotations

import importlib
import json
import math
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"


def test_bench_cycle_quick_writes_its_rows(monkeypatch, tmp_path):
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    results = importlib.import_module("_results")
    monkeypatch.setattr(results, "RESULTS", tmp_path)
    bench = importlib.import_module("bench_cycle")
    rows = bench.main(["--quick"])
    (path,) = tmp_path.glob("*-cpu-quick.json")
    record = json.loads(path.read_text())
    assert {"command", "machine", "torch", "threads", "date", "rows"} <= record.keys()
    assert record["rows"] == rows and [(r["row"], r["mode"]) for r in rows] == [("reach", "eager")]
    (row,) = rows
    for key in ("update_ms", "step_ms", "cycle_ms", "agent_steps_per_s"):
        assert math.isfinite(row[key]) and row[key] > 0, key
    assert row["reference_cycle_ms"] == bench.ROWS["reach"].reference_cycle_ms
