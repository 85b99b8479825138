"""The general-control tasks (``random_bodies``, ``reacher``) on the seeds they were tuned on and on seeds never
looked at, with the library's recipe.

Tuning seeds: ``random_bodies`` seed 0 (its 100 bodies) and the exploratory bodies drawn while building the
recipe; ``reacher`` episodes 0–9. Report seeds: ``random_bodies`` seed 100, ``reacher`` episodes 100–199.

    python benchmarks/bench_general.py [--bodies 100] [--episodes 100] [--only random_bodies,reacher]
        [--splits tuning,report] [--rows 0,1,...] [--merge]

``--rows`` picks entries of ``RUNS`` by index (default: all that ``--only`` and ``--splits`` leave).

``--merge`` keeps the stored rows of ``results/general_control.json`` that this run does not measure, each
with the ``command`` and ``date`` of the run that measured it (rows are matched by task, split and
overrides).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

import torch
from _results import RESULTS, write_results

from pcaif.runner import resolve_config
from pcaif.tasks import get_task

RUNS = [
    ("random_bodies", "tuning", {"seed": 0}),
    ("random_bodies", "report", {"seed": 100}),
    ("random_bodies", "tuning", {"seed": 0, "torque": True}),
    ("random_bodies", "report", {"seed": 100, "torque": True}),
    ("reacher", "tuning", {"seed": 0, "batch_size": 10}),
    ("reacher", "report", {"seed": 100}),
    ("reacher", "report", {"seed": 100, "learn_kinematics": True}),
]


def run(task: str, overrides: dict) -> dict:
    job = get_task(task)(resolve_config(task, overrides))
    start = time.perf_counter()
    if job.loops:
        with tempfile.TemporaryDirectory() as out:
            metrics, _ = job.run(out, progress=False)
    else:
        from pcaif.runner import record_task

        job, data = record_task(task, overrides)
        metrics = job.metrics(data)
    return metrics | {"seconds": time.perf_counter() - start}


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bodies", type=int, default=100)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--only", default="random_bodies,reacher")
    parser.add_argument("--name", default="general_control")
    parser.add_argument("--splits", default="tuning,report", help="which seeds: tuning, report or both")
    parser.add_argument("--merge", action="store_true", help="keep the stored rows this run does not measure")
    parser.add_argument("--rows", default="", help="indices into RUNS (default: every one)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    rows, picked = [], {int(i) for i in args.rows.split(",") if i} or set(range(len(RUNS)))
    for i, (task, seeds, overrides) in enumerate(RUNS):
        if task not in args.only.split(",") or seeds not in args.splits.split(",") or i not in picked:
            continue
        overrides = dict(overrides)
        if task == "random_bodies":
            overrides["bodies"] = args.bodies
        elif "batch_size" not in overrides:
            overrides["batch_size"] = args.episodes
        metrics = run(task, overrides)
        row = {"task": task, "seeds": seeds, "overrides": overrides, **metrics}
        print({k: row[k] for k in row if k not in ("successes_by_links",)})
        rows.append(row)
    if args.merge:
        rows = _merged(RESULTS / f"{args.name}.json", rows)
    write_results(args.name, rows)
    return rows


def _key(row: dict) -> str:
    return json.dumps([row["task"], row["seeds"], row["overrides"]], sort_keys=True)


def _merged(path, rows: list[dict]) -> list[dict]:
    """The stored rows of ``path`` with those measured now replaced; a kept row carries its run's command and date."""
    if not path.is_file():
        return rows
    stored = json.loads(path.read_text())
    new = {_key(r): r for r in rows}
    kept = []
    for row in stored["rows"]:
        if _key(row) in new:
            kept.append(new.pop(_key(row)))
        else:
            kept.append({"command": row.get("command", stored["command"]), "date": row.get("date", stored["date"])} | row)
    return kept + list(new.values())


if __name__ == "__main__":
    main()
