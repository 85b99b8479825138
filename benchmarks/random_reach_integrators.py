"""``random_reach`` per mode and integrator: success rate, steps to reach and ms a step, on chosen seeds.

    python benchmarks/random_reach_integrators.py                       # report seeds 100-102, every mode
    python benchmarks/random_reach_integrators.py --seeds 0 1 --modes static --steps 400

Each run is the task as configured (``configs/random_reach.yaml``: 20 trials, 600 steps) with one
integrator setting: ``euler16`` (the YAML's 16 Euler substeps), ``implicit_h4`` (one linearly implicit
step a plant step, its Hessian every 4 steps) or ``exponential_h4`` (one exponential step, the same Hessian;
``docs/integrators.md``). ``ms_per_step`` is the rollout's,
on one thread; a run that diverges is recorded with its error. Rows go to
``results/random_reach_integrators.json`` (``--results NAME``: ``results/NAME.json``).
"""

from __future__ import annotations

import argparse
import json
import os
import time
import warnings

import _results
import torch
from _results import write_results

SETTINGS = {
    "euler16": {},
    "implicit_h4": {"integrator": {"substeps": 1, "method": "implicit", "hessian_every": 4}},
    "exponential_h4": {"integrator": {"substeps": 1, "method": "exponential", "hessian_every": 4}},
}
KEPT = ("success_rate", "mean_steps_to_reach", "final_error_median", "collisions", "min_clearance")


def run(mode: str, setting: str, seed: int, steps: int | None) -> dict:
    """One run's metrics (``KEPT``), ``ms_per_step`` and ``build_s`` (building, the planner included)."""
    from pcaif.rollout import Recorder, rollout
    from pcaif.runner import build_job, resolve_config
    from pcaif.tasks import get_task

    overrides = {"mode": mode, "seed": seed, **SETTINGS[setting]} | ({"steps": steps} if steps else {})
    cfg = resolve_config("random_reach", overrides)
    job = get_task("random_reach")(cfg)
    row = {"mode": mode, "setting": setting, "seed": seed, "load_before": [round(x, 2) for x in os.getloadavg()]}
    started = time.perf_counter()
    agent, plant = build_job(job)
    row["build_s"] = round(time.perf_counter() - started, 2)
    recorder = Recorder()
    try:
        result = rollout(agent, plant, cfg.steps, seed=seed, callbacks=[recorder], progress=False)
    except Exception as err:  # a divergence is a result here
        return row | {"error": f"{type(err).__name__}: {err}".splitlines()[0]}
    metrics = job.metrics(recorder.data)
    return row | {k: metrics[k] for k in KEPT if k in metrics} | {"ms_per_step": round(result.ms_per_step, 2)}


def kept_rows(modes: set[str], name: str = "random_reach_integrators") -> list[dict]:
    """The stored rows of ``results/<name>.json`` of the modes not in ``modes``, each with the ``command``, ``date``
    and ``note`` of its run."""
    path = _results.RESULTS / f"{name}.json"
    if not path.exists():
        return []
    old = json.loads(path.read_text())
    since = {"command": old["command"], "date": old["date"], "note": old.get("note", "")}
    return [since | row for row in old["rows"] if row["mode"] not in modes]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", nargs="*", type=int, default=[100, 101, 102])
    parser.add_argument("--modes", nargs="*", default=["static", "avoid", "moving"])
    parser.add_argument("--settings", nargs="*", default=list(SETTINGS), choices=list(SETTINGS))
    parser.add_argument("--steps", type=int, default=None, help="steps a run (default: the YAML's)")
    parser.add_argument("--note", default="", help="what else ran on the machine, kept with the figures")
    parser.add_argument("--merge", action="store_true", help="keep the stored rows of the modes not run now")
    parser.add_argument("--results", default="random_reach_integrators", help="the results file's name (no .json)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    warnings.simplefilter("ignore")  # the planner's warning about a bad plan shows in the metrics
    rows = []
    for mode in args.modes:
        for seed in args.seeds:
            for setting in args.settings:  # interleaved, so that both see the same load
                rows.append(run(mode, setting, seed, args.steps))
                print(json.dumps(rows[-1]), flush=True)
    if args.merge:
        rows = kept_rows(set(args.modes), args.results) + rows
    write_results(args.results, rows, note=args.note)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
