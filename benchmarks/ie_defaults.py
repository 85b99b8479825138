"""The Chapter 3 IE tasks on the library's defaults: each task's metrics with its settings of before (the
overrides its YAML held at 80dc153, restated here) and now (its YAML), seed by seed.

    python benchmarks/ie_defaults.py [--tasks a,b] [--seeds 0,1,2] [--variants before,now] [--steps N] [--merge]

A row: task, seed, variant, the Euler substeps the agent took, the task's reach metrics (``steps_to_reach``,
``final_error``, ``final_errors``, ``min_clearance``, ``max_orientation_error_deg``) and seconds of the run
(one thread), the load average at its end and the command that made it. Results go to
``benchmarks/results/ie_defaults.json``; with ``--merge`` the stored rows of other (task, seed, variant) are kept.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time

import _results
import torch
from _results import write_results

from pcaif.runner import record_task

#: what each task's YAML set at 80dc153 beyond its scene, as overrides of the current defaults
BEFORE = {
    "deep_reach": {"body.length_unit": 80.0, "integrator.substeps": 1},
    "kinematic_tree": {"body.length_unit": 80.0, "ie.pi_extrinsic": 3.0, "integrator.substeps": 4},
    "human_body": {"body.length_unit": 80.0, "ie.pi_extrinsic": 3.0, "integrator.substeps": 4, "repulsion.gain": 4.0},
    "keep_orientation": {"integrator.substeps": 1},
    "reach_avoid": {"body.length_unit": 150.0, "ie.pi_extrinsic": 3.0, "integrator.substeps": 4},
}
METRICS = ("steps_to_reach", "final_error", "final_errors", "min_clearance", "max_orientation_error_deg")


def run(task: str, seed: int, variant: str, steps: int | None = None) -> dict:
    overrides = {"seed": seed, **(BEFORE[task] if variant == "before" else {}), **({"steps": steps} if steps else {})}
    start = time.perf_counter()
    job, data = record_task(task, overrides)
    metrics = job.metrics(data)
    row = {"task": task, "seed": seed, "variant": variant, "substeps": job.cfg.integrator.substeps}
    row |= {k: metrics[k] for k in METRICS if k in metrics}
    command = shlex.join(["python", "benchmarks/ie_defaults.py", *sys.argv[1:]])
    return row | {"wall_s": time.perf_counter() - start, "load": os.getloadavg()[0], "command": command}


def merged(rows: list[dict]) -> list[dict]:
    """The stored rows of other (task, seed, variant), then ``rows``."""
    path = _results.RESULTS / "ie_defaults.json"
    stored = json.loads(path.read_text())["rows"] if path.exists() else []
    key = lambda r: (r["task"], r["seed"], r["variant"])  # noqa: E731
    new = {key(r) for r in rows}
    return [r for r in stored if key(r) not in new] + rows


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default=",".join(BEFORE), help="comma-separated tasks (default: all five)")
    parser.add_argument("--seeds", default="0", help="comma-separated seeds (default 0)")
    parser.add_argument("--variants", default="before,now", help="before and/or now")
    parser.add_argument("--steps", type=int, help="plant steps a run (default: the task's)")
    parser.add_argument("--merge", action="store_true", help="keep the results' rows of other (task, seed, variant)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    rows = []
    for task in args.tasks.split(","):
        for seed in (int(s) for s in args.seeds.split(",")):
            for variant in args.variants.split(","):
                rows.append(run(task, seed, variant, args.steps))
                print({k: round(v, 3) if isinstance(v, float) else v for k, v in rows[-1].items()}, flush=True)
    if args.merge:
        rows = merged(rows)
    write_results("ie_defaults", rows)
    return rows


if __name__ == "__main__":
    main()
