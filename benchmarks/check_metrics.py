"""Check that every task's ``metrics.json`` is unchanged: run each task at seeds 0, 1, 2 and compare.

    python benchmarks/check_metrics.py --write      # record the reference figures
    python benchmarks/check_metrics.py              # compare against them (exit 1 on a difference)

Timing fields (``wall_s``, ``ms_per_step``), file lists and ``status`` are left out. Runs are single-threaded so that
reductions sum in the same order every time. Values are compared as printed (float32 runs) or to
``FLOAT64_TOL`` (``--set dtype=float64`` runs, with ``--float64``).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

RESULTS = Path(__file__).parent / "results" / "task_metrics.json"
SEEDS = (0, 1, 2)
IGNORED = {"wall_s", "ms_per_step", "files", "status"}  # status: "completed" (a run that fails raises)
FLOAT64_TOL = 1e-9  #: relative difference allowed between float64 runs (the issue's "equal to 1e-9")


def run_one(task: str, seed: int, float64: bool) -> dict:
    import torch

    torch.set_num_threads(1)
    from pcaif.runner import run_task

    overrides = {"seed": seed} | ({"dtype": "float64"} if float64 else {})
    with tempfile.TemporaryDirectory() as out:
        metrics = run_task(task, overrides=overrides, out=out, progress=False)
    return {k: v for k, v in metrics.items() if k not in IGNORED}


def differences(old, new, path: str, tol: float) -> list[str]:
    if isinstance(old, dict) and isinstance(new, dict):
        out = [f"{path}.{k}: missing" for k in old.keys() - new.keys()]
        out += [f"{path}.{k}: new" for k in new.keys() - old.keys()]
        for k in old.keys() & new.keys():
            out += differences(old[k], new[k], f"{path}.{k}", tol)
        return out
    if isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        return [d for i, (a, b) in enumerate(zip(old, new, strict=True)) for d in differences(a, b, f"{path}[{i}]", tol)]
    if isinstance(old, float) and isinstance(new, (int, float)):
        same = old == new or (math.isnan(old) and math.isnan(new)) or abs(old - new) <= tol * max(abs(old), abs(new))
        return [] if same else [f"{path}: {old!r} -> {new!r}"]
    return [] if old == new else [f"{path}: {old!r} -> {new!r}"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="record the figures instead of comparing")
    parser.add_argument("--float64", action="store_true", help="run in float64 (compared to 1e-9)")
    parser.add_argument("--tasks", nargs="*", help="only these tasks")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args(argv)
    from pcaif.tasks import list_tasks

    tasks = args.tasks or list(list_tasks())
    key = "float64" if args.float64 else "float32"
    jobs = [(t, s) for t in tasks for s in SEEDS]
    started = time.perf_counter()
    with ProcessPoolExecutor(args.jobs) as pool:
        results = list(pool.map(run_one, *zip(*jobs, strict=True), [args.float64] * len(jobs)))
    runs = {f"{t}/seed{s}": m for (t, s), m in zip(jobs, results, strict=True)}
    stored = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    if args.write:
        stored[key] = stored.get(key, {}) | runs
        stored["command"] = "python benchmarks/check_metrics.py --write" + (" --float64" if args.float64 else "")
        stored["machine"] = f"{platform.machine()}, {platform.system()}, python {platform.python_version()}"
        stored["date"] = time.strftime("%Y-%m-%d")
        RESULTS.write_text(json.dumps(stored, indent=1, sort_keys=True))
        print(f"wrote {len(runs)} runs to {RESULTS} in {time.perf_counter() - started:.0f} s")
        return 0
    tol = FLOAT64_TOL if args.float64 else 0.0
    problems = []
    for name, metrics in runs.items():
        if name not in stored.get(key, {}):
            problems.append(f"{name}: no recorded figures")
            continue
        problems += differences(stored[key][name], metrics, name, tol)
    for line in problems:
        print(line)
    print(f"{len(runs)} runs ({key}), {len(problems)} differences, {time.perf_counter() - started:.0f} s")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
