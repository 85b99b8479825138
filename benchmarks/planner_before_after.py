"""The posture planner of a base revision against the current one, on a task's scene, in one process.

    python benchmarks/planner_before_after.py --base 0ca53ca                     # reach_avoid, 2 rounds
    python benchmarks/planner_before_after.py --base 0ca53ca --task random_reach --set mode=avoid --rounds 1

The scene is the one the task's build hands its planner (the agent is not built further). The base's
``pcaif/hierarchy/planning.py`` is read with ``git show`` and loaded beside the current module; both plan
the same scene with the same settings, in turn (base first in odd rounds), on one thread. Each row: the
seconds a plan took, and the chosen paths' smallest clearance, largest reach error and their energies, so
that the two can be seen to give the same plan. ``--no-prune`` makes a current planner descend every restart
to the end (``PosturePlanner(prune=False)``), the algorithm of a base from before the halving of the restarts;
with the halving, the plan is the same only where the full descent's choice survives it. Rows go to
``results/planner_before_after.json``.
"""

from __future__ import annotations

import argparse
import importlib.util
import inspect
import json
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import torch
import yaml
from _results import write_results

ROOT = Path(__file__).resolve().parent.parent


def base_module(commit: str):
    """The base revision's planning module, loaded as a sibling of ``pcaif.hierarchy.planning``."""
    source = subprocess.run(
        ["git", "show", f"{commit}:pcaif/hierarchy/planning.py"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout
    path = Path(tempfile.mkdtemp()) / "planning_base.py"
    path.write_text(source)
    spec = importlib.util.spec_from_file_location("pcaif.hierarchy._planning_base", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def scene(task: str, overrides: dict):
    """``(planner, start, target, obstacles)`` as the task's build passes them to its planner."""
    import pcaif.hierarchy.planning as current
    from pcaif.runner import build_job, resolve_config
    from pcaif.tasks import get_task

    captured = {}

    def capture(planner, start, target, obstacles):
        captured["call"] = (planner, start, target, obstacles)
        raise KeyboardInterrupt  # stop the build here

    plan = current.PosturePlanner.__call__
    current.PosturePlanner.__call__ = capture
    try:
        job = get_task(task)(resolve_config(task, overrides))
        job.prepare()
        build_job(job)
    except KeyboardInterrupt:
        pass
    finally:
        current.PosturePlanner.__call__ = plan
    return captured["call"]


def plan_with(module, planner, start, target, obstacles, prune: bool = True) -> dict:
    """Plan the scene with ``module``'s planner of ``planner``'s settings (and ``prune`` where the module's planner
    takes it); the time and the plan's figures."""
    kept = ("waypoints", "samples", "restarts", "iters", "seed", "lr", "spread", "max_step")
    settings = {k: getattr(planner, k) for k in kept}
    if "prune" in inspect.signature(module.PosturePlanner).parameters:
        settings["prune"] = prune
    lower, upper = planner.limits if planner.limits is not None else (None, None)
    other = module.PosturePlanner(planner.ie, planner.link, planner.radii.tolist(), planner.margin, lower, upper, **settings)
    started = time.perf_counter()
    plan = other(start, target, obstacles)
    seconds = time.perf_counter() - started
    return {
        "plan_s": round(seconds, 2),
        "clearance_min": float(plan.clearance.min()),
        "reach_error_max": float(plan.reach_error.max()),
        "energy": [round(float(e), 4) for e in plan.energy],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", required=True, help="the revision to compare with (a commit)")
    parser.add_argument("--task", default="reach_avoid")
    parser.add_argument("--set", nargs="*", default=[], help="key=value overrides of the task's config")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--no-prune", action="store_true", help="the current planner descends every restart to the end")
    parser.add_argument("--note", default="", help="what else ran on the machine, kept with the figures")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    warnings.simplefilter("ignore")
    import pcaif.hierarchy.planning as current
    from pcaif.progress import showing

    overrides = {k: yaml.safe_load(v) for k, _, v in (item.partition("=") for item in args.set)}
    call = scene(args.task, overrides)
    modules = {"base": base_module(args.base), "current": current}
    rows = []
    with showing(False):
        for r in range(args.rounds):
            for name in ("base", "current") if r % 2 == 0 else ("current", "base"):
                row = {"task": args.task, "revision": name, "round": r}
                rows.append(row | plan_with(modules[name], *call, prune=not args.no_prune))
                print(json.dumps(rows[-1]), flush=True)
    write_results("planner_before_after", rows, base=args.base, note=args.note)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
