"""Per-seed outcomes of the two deep hybrid tasks (issue 15) on the tuning seeds 0-9 and the report seeds 100-109.

    python benchmarks/hybrid_seeds.py            # both tasks, both seed sets (about 5 minutes on 2 cores)

Each task runs its ten scenes as one batch (``--set seeds=10``, from seed 0 and from seed 100), single-threaded, as
configured; the rows are the metrics ``docs/tasks.md`` tabulates. Results: ``benchmarks/results/hybrid_seeds.json``.
"""

from __future__ import annotations

import argparse
import os

from _results import write_results

KEYS = {
    "pick_and_place": ["first_in_reach", "steps_to_pick", "steps_to_place", "drops", "successes", "median_steps_to_pick"],
    "tool_use": [
        "steps_to_grasp",
        "steps_to_ball",
        "mean_tip_ball_dist_last500",
        "tool_length_error_rel",
        "goal_met",
        "median_tip_ball_dist_last500",
    ],
}
FIRST_SEEDS = (0, 100)  #: tuning seeds 0-9, report seeds 100-109


def measure(task: str, seed: int, steps: int | None = None) -> dict:
    """The ten scenes from ``seed`` of ``task`` (``steps``: the task's own when ``None``): the metrics of :data:`KEYS`."""
    import torch

    torch.set_num_threads(1)
    from pcaif.runner import record_task

    job, data = record_task(task, {"seed": seed, "seeds": 10} | ({} if steps is None else {"steps": steps}))
    metrics = job.metrics(data)
    return {"task": task, "seeds": f"{seed}-{seed + 9}", **{k: metrics[k] for k in KEYS[task]}}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="*", default=list(KEYS), choices=list(KEYS))
    parser.add_argument("--steps", type=int, help="steps a run (default: the task's; a smoke test's few)")
    args = parser.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    rows = [measure(task, seed, args.steps) for task in args.tasks for seed in FIRST_SEEDS]
    write_results("hybrid_seeds", rows, load=os.getloadavg())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
