"""Speed of the ``affordances`` agent: ms/step at batch 1 and agent-steps/s at batch 1024 (CPU).

A step is one perception–action cycle: sensors, inference and action update, plant step. The
reference implementation's figure (DESIGN.md §5, 2-core CPU, single agent) is printed beside ours.

    python benchmarks/bench_affordances.py [--steps 300] [--no-compile]   # writes results/bench_affordances.json
"""

from __future__ import annotations

import argparse

import torch
from _results import write_results
from _timing import time_rollout

from pcaif.runner import resolve_config
from pcaif.tasks import get_task

REFERENCE_MS_PER_STEP = 3.3  #: the paper's code, affordances task, 2-core CPU


def measure(batch: int, steps: int, compiled: bool) -> tuple[float, float]:
    """Returns (ms per step, seconds spent compiling)."""
    cfg = resolve_config("affordances", {"batch_size": batch})
    agent, plant = get_task("affordances")(cfg).build()
    return time_rollout(agent, plant, steps, compiled)


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--no-compile", action="store_true", help="eager mode only")
    args = parser.parse_args(argv)
    modes = [False] if args.no_compile else [False, True]
    rows = []
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    print(f"{'mode':9s} {'batch':>5s} {'ms/step':>9s} {'agent-steps/s':>14s} {'compile s':>9s} {'reference ms/step':>18s}")
    for compiled in modes:
        for batch in (1, 1024):
            ms, compile_s = measure(batch, args.steps, compiled)
            row = {
                "mode": "compiled" if compiled else "eager",
                "batch": batch,
                "ms_per_step": ms,
                "agent_steps_per_s": 1000 * batch / ms,
                "compile_s": compile_s,
            }
            rows.append(row)
            ref = f"{REFERENCE_MS_PER_STEP:.1f}" if batch == 1 else f"{1000 / REFERENCE_MS_PER_STEP:.0f} agent-steps/s"
            print(f"{row['mode']:9s} {batch:5d} {ms:9.3f} {row['agent_steps_per_s']:14.0f} {compile_s:9.1f} {ref:>18s}")
    write_results("bench_affordances", rows)
    return rows


if __name__ == "__main__":
    main()
