"""Cost of one step of an IE-hierarchy agent as the body grows (level-parallel energy, DESIGN.md §3).

The bodies of the Chapter 3 tasks: 4 links (``reach_avoid``, without its obstacle), 8 (``deep_reach``),
23 (``human_body``, without its ball) and 28 (``kinematic_tree``), each reaching its targets. One
perception–action cycle (sensors, one autograd step of the whole hierarchy, plant step), after warm-up,
on the CPU, at batch 1 and 1024; the agent's step alone (sensors, checks, update, on a fixed observation);
and its update alone (every substep of one plant step: the energy, its gradient and the Euler step of
beliefs and action, without the plant, the sensors and the recording).

A step is one Euler step of the whole hierarchy by default (``--substeps 1``, with the paper's
``Π_e`` 0.75, which one step at dt 0.3 keeps stable), so that bodies compare at equal work; with
``--substeps K`` every task runs ``K`` (its own ``Π_e``; the tasks' defaults are 1 to 16).

    python benchmarks/bench_ie.py [--steps 200] [--compile] [--substeps 1]
"""

from __future__ import annotations

import argparse

import torch
from _results import write_results
from _timing import time_rollout, time_step, time_update

from pcaif.bodies import build_ie_arm
from pcaif.runner import resolve_config

TASKS = {4: "reach_avoid", 8: "deep_reach", 23: "human_body", 28: "kinematic_tree"}
REFERENCE = {
    4: "3.4 (autograd)",
    8: "6.0 (autograd, 8-DoF + fingers)",
    23: "0.38 (hand-derived numpy)",
    28: "0.35 (hand-derived numpy)",
}


def measure(links: int, batch: int, steps: int, compiled: bool, substeps: int) -> tuple[float, float, float, float, int]:
    """``(ms per cycle, ms per agent step, ms per agent update, compile s, substeps)``."""
    stable = {"ie.pi_extrinsic": 0.75} if substeps == 1 else {}  # the tasks' stiffer Π_e need their substeps
    cfg = resolve_config(TASKS[links], {"batch_size": batch, "obstacles": [], "integrator.substeps": substeps, **stable})
    assert len(cfg.body.spec()) == links
    agent, plant, _ = build_ie_arm(cfg, cfg.integrator, batch_size=cfg.batch_size, seed=cfg.seed)
    ms, compile_s = time_rollout(agent, plant, steps, compiled)
    return ms, time_step(agent, plant, steps), time_update(agent, plant, steps), compile_s, agent.substeps


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--compile", action="store_true", help="also measure the compiled update")
    parser.add_argument("--substeps", type=int, default=1, help="Euler steps per plant step (default 1)")
    args = parser.parse_args(argv)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    print(
        f"{'mode':9s} {'links':>5s} {'task':15s} {'K':>2s} {'batch':>5s} {'ms/step':>9s} {'agent ms':>9s} {'update ms':>9s} "
        f"{'agent-steps/s':>14s} {'compile s':>9s}  reference ms/step"
    )
    rows = []
    for compiled in [False, True] if args.compile else [False]:
        for links, task in TASKS.items():
            for batch in (1, 1024):
                ms, step_ms, update_ms, compile_s, substeps = measure(links, batch, args.steps, compiled, args.substeps)
                mode = "compiled" if compiled else "eager"
                ref = REFERENCE.get(links, "") if batch == 1 else ""
                print(
                    f"{mode:9s} {links:5d} {task:15s} {substeps:2d} {batch:5d} {ms:9.3f} {step_ms:9.3f} {update_ms:9.3f} "
                    f"{1000 * batch / ms:14.0f} {compile_s:9.1f}  {ref}"
                )
                rows.append(
                    {
                        "mode": mode,
                        "links": links,
                        "task": task,
                        "substeps": substeps,
                        "batch": batch,
                        "ms_per_step": ms,
                        "agent_ms": step_ms,
                        "update_ms": update_ms,
                        "agent_steps_per_s": 1000 * batch / ms,
                        "compile_s": compile_s,
                        "reference_ms_per_step": ref,
                    }
                )
    write_results("bench_ie", rows)
    return rows


if __name__ == "__main__":
    main()
