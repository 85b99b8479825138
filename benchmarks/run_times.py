"""How long each task takes as configured: ``pcaif run <task> --no-progress``, one task at a time.

    python benchmarks/run_times.py                  # every task, into results/run_times.json
    python benchmarks/run_times.py --tasks reach tmaze --note "shared with two test runs"
    python benchmarks/run_times.py --tasks pick_and_place --merge   # add a new task, keep the other rows

For each task: ``command_s``, the whole command as a user waits for it (start-up and imports included), and from
its ``metrics.json`` ``wall_s`` (config to metrics: building, planning, compiling, running, plotting), ``steps``
(a training job's optimiser steps; ``random_bodies``' steps a body, with ``bodies``), ``batch_size`` and
``ms_per_step`` where the task reports it. The load average (``os.getloadavg``) is recorded before and after each run: on a shared
machine the figures grow with it.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _results
import yaml
from _results import write_results

PCAIF = Path(sys.executable).with_name("pcaif")  #: the venv's command, as the README runs it


def uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def time_task(task: str) -> dict:
    """Run ``task`` as configured in a fresh process; its times, its figures' step count and the load around it."""
    with tempfile.TemporaryDirectory() as out:
        before, started = load(), time.perf_counter()
        done = subprocess.run([str(PCAIF), "run", task, "--no-progress", "--out", out], capture_output=True, text=True)
        command_s = time.perf_counter() - started
        row = {"task": task, "command_s": round(command_s, 1), "load_before": before, "load_after": load()}
        if done.returncode != 0:
            return row | {"error": done.stderr.strip().splitlines()[-1] if done.stderr.strip() else f"exit {done.returncode}"}
        metrics = json.loads((Path(out) / "metrics.json").read_text())
        config = yaml.safe_load((Path(out) / "config.yaml").read_text())
    # a loop task's metrics count bodies (random_bodies: ``steps`` each), a training job's optimiser steps
    row |= {
        "steps": metrics.get("steps", config["steps"]),
        "batch_size": config["batch_size"],
        "wall_s": round(metrics["wall_s"], 1),
    }
    row |= {k: metrics[k] for k in ("bodies", "epochs") if k in metrics}
    return row | ({"ms_per_step": round(metrics["ms_per_step"], 2)} if "ms_per_step" in metrics else {})


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="*", help="only these tasks (default: every task)")
    parser.add_argument("--note", default="", help="what else ran on the machine, kept with the figures")
    parser.add_argument(
        "--merge", action="store_true", help="keep the stored rows of the tasks not measured now (each with its own command)"
    )
    args = parser.parse_args(argv)
    from pcaif.tasks import list_tasks

    rows, uptime_before = [], uptime()
    for task in args.tasks or list(list_tasks()):
        rows.append(time_task(task))
        print(json.dumps(rows[-1]), flush=True)
    if args.merge:
        rows = sorted(rows + kept_rows({row["task"] for row in rows}), key=lambda row: row["task"])
    write_results("run_times", rows, uptime_before=uptime_before, uptime_after=uptime(), note=args.note)
    return 0


def kept_rows(measured: set[str]) -> list[dict]:
    """The stored rows of the tasks not in ``measured``, each with the ``command``, ``date`` and ``uptime`` of
    the run that measured it."""
    path = _results.RESULTS / "run_times.json"
    if not path.exists():
        return []
    old = json.loads(path.read_text())
    since = {"command": old["command"], "date": old["date"], "uptime": [old["uptime_before"], old["uptime_after"]]}
    return [since | row for row in old["rows"] if row["task"] not in measured]


if __name__ == "__main__":
    raise SystemExit(main())
