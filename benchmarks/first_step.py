"""How long each task makes a user wait before its first step: ``run_task(task, steps=1)``, imports excluded.

    python benchmarks/first_step.py                          # every task, into results/first_step.json
    python benchmarks/first_step.py --tasks reach_avoid random_reach --set random_reach:mode=avoid --merge

Each task runs in a fresh process that first imports torch, TensorBoard, matplotlib, pcaif and the task's module (not
timed), then times ``pcaif.runner.run_task(task, overrides={"steps": 1, ...}, progress=False)``: resolving
the config, building the agent and plant (the posture planner included), compiling where the config
asks, one step, the metrics and the plots of one step. ``build_s`` is the part before the first step
(``build_job`` with the agent's move and compile). Torch runs with its default thread count, as ``pcaif
run`` does; the load average (``os.getloadavg``) is recorded around each run: on a shared machine the
figures grow with it.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

import _results
from _results import write_results

CHILD = r"""
import json, sys, tempfile, time, warnings
import matplotlib.pyplot, torch, torch.utils.tensorboard
import pcaif.runner as runner
from pcaif.tasks import get_task
task, overrides = sys.argv[1], json.loads(sys.argv[2])
get_task(task)
build = runner.build_job
spent = {}
def timed(job):
    started = time.perf_counter()
    try:
        return build(job)
    finally:
        spent["build_s"] = time.perf_counter() - started
runner.build_job = timed
with tempfile.TemporaryDirectory() as out, warnings.catch_warnings():
    warnings.simplefilter("ignore")
    started = time.perf_counter()
    runner.run_task(task, overrides={"steps": 1, **overrides}, out=out, progress=False)
    spent["first_step_s"] = time.perf_counter() - started
print(json.dumps({k: round(v, 2) for k, v in spent.items()}))
"""


def load() -> list[float]:
    return [round(x, 2) for x in os.getloadavg()]


def time_task(task: str, overrides: dict) -> dict:
    """``first_step_s`` and ``build_s`` of ``task`` with ``overrides``, in a fresh process."""
    row = {"task": task, **({"overrides": overrides} if overrides else {}), "load_before": load()}
    done = subprocess.run([sys.executable, "-c", CHILD, task, json.dumps(overrides)], capture_output=True, text=True)
    row["load_after"] = load()
    if done.returncode != 0:
        return row | {"error": done.stderr.strip().splitlines()[-1] if done.stderr.strip() else f"exit {done.returncode}"}
    return row | json.loads(done.stdout.strip().splitlines()[-1])


def parse_sets(sets: list[str]) -> dict[str, list[dict]]:
    """``["task:key=value,key=value", ...]`` → ``{task: [{key: value, ...}, ...]}``: one more run of ``task`` an
    item (values parsed as YAML scalars)."""
    import yaml

    out: dict[str, list[dict]] = {}
    for item in sets:
        task, _, assignments = item.partition(":")
        overrides = {}
        for assignment in assignments.split(","):
            key, _, value = assignment.partition("=")
            if not key or not value:
                raise SystemExit(f"--set wants task:key=value[,key=value], got {item!r}")
            overrides[key] = yaml.safe_load(value)
        out.setdefault(task, []).append(overrides)
    return out


def kept_rows(measured: set[str]) -> list[dict]:
    """The stored rows of the tasks not in ``measured``, each with the ``command`` and ``date`` of its run."""
    path = _results.RESULTS / "first_step.json"
    if not path.exists():
        return []
    old = json.loads(path.read_text())
    return [{"command": old["command"], "date": old["date"]} | row for row in old["rows"] if row["task"] not in measured]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="*", help="only these tasks (default: every task)")
    parser.add_argument("--set", nargs="*", default=[], help="task:key=value[,key=value]: one more run of the task with these")
    parser.add_argument("--merge", action="store_true", help="keep the stored rows of the tasks not measured now")
    parser.add_argument("--note", default="", help="what else ran on the machine, kept with the figures")
    args = parser.parse_args(argv)
    from pcaif.tasks import list_tasks

    extra = parse_sets(args.set)
    rows = []
    for task in args.tasks or list(list_tasks()):
        for overrides in [{}, *extra.get(task, [])]:
            rows.append(time_task(task, overrides))
            print(json.dumps(rows[-1]), flush=True)
    if args.merge:
        rows = sorted(rows + kept_rows({row["task"] for row in rows}), key=lambda row: row["task"])
    write_results("first_step", rows, note=args.note)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
