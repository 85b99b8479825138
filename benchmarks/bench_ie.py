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

One thread by default (``--threads``), as the reference figures beside the rows (DESIGN.md §7: the paper's
autograd code for 4 and 8 links, the authors' hand-derived numpy code for 23 and 28, agent / whole cycle ms).
Every configuration is built once; each of ``--rounds`` rounds times all of them in turn (interleaved, so
that a change of the machine's load hits all alike), and each figure is the median over the rounds.

    python benchmarks/bench_ie.py [--steps 200] [--rounds 3] [--compile] [--substeps 1] [--threads 1]
"""

from __future__ import annotations

import argparse
import os
import statistics

import torch
from _results import write_results
from _timing import time_rollout, time_step, time_update

from pcaif.bodies import build_ie_arm
from pcaif.runner import resolve_config

TASKS = {4: "reach_avoid", 8: "deep_reach", 23: "human_body", 28: "kinematic_tree"}
#: the reference code's agent and whole-cycle ms at one thread (DESIGN.md §7)
REFERENCE = {
    4: (2.81, 3.57, "autograd"),
    8: (5.58, 6.70, "autograd"),
    23: (0.39, 0.76, "hand-derived numpy"),
    28: (0.52, 1.08, "hand-derived numpy"),
}


def build(links: int, batch: int, compiled: bool, substeps: int):
    """``(agent, plant, compile s)``: the body's agent and plant, compiled (and run for its compilation) when asked."""
    stable = {"ie.pi_extrinsic": 0.75} if substeps == 1 else {}  # the tasks' stiffer Π_e need their substeps
    cfg = resolve_config(TASKS[links], {"batch_size": batch, "obstacles": [], "integrator.substeps": substeps, **stable})
    assert len(cfg.body.spec()) == links
    agent, plant, _ = build_ie_arm(cfg, cfg.integrator, batch_size=cfg.batch_size, seed=cfg.seed)
    _, compile_s = time_rollout(agent, plant, 1, compiled)
    return agent, plant, compile_s


def time_round(agent, plant, steps: int) -> tuple[float, float, float]:
    """``(ms per cycle, ms per agent step, ms per agent update)``, one round."""
    return time_rollout(agent, plant, steps, False)[0], time_step(agent, plant, steps), time_update(agent, plant, steps)


def measure(links: int, batch: int, steps: int, compiled: bool, substeps: int) -> tuple[float, float, float, float, int]:
    """``(ms per cycle, ms per agent step, ms per agent update, compile s, substeps)``, one round."""
    agent, plant, compile_s = build(links, batch, compiled, substeps)
    return (*time_round(agent, plant, steps), compile_s, agent.substeps)


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds; each figure is their median")
    parser.add_argument("--compile", action="store_true", help="also measure the compiled update")
    parser.add_argument("--substeps", type=int, default=1, help="Euler steps per plant step (default 1)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads (default 1, as the reference)")
    args = parser.parse_args(argv)
    torch.set_num_threads(args.threads)
    load_before = os.getloadavg()
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, medians of {args.rounds} interleaved rounds")
    keys = [
        (mode, links, batch)
        for mode in (["eager", "compiled"] if args.compile else ["eager"])
        for links in TASKS
        for batch in (1, 1024)
    ]
    built = {key: build(key[1], key[2], key[0] == "compiled", args.substeps) for key in keys}
    times = {key: [] for key in keys}
    for _ in range(args.rounds):
        for key in keys:
            times[key].append(time_round(*built[key][:2], args.steps))
    print(
        f"{'mode':9s} {'links':>5s} {'task':15s} {'K':>2s} {'batch':>5s} {'ms/step':>9s} {'agent ms':>9s} {'update ms':>9s} "
        f"{'agent-steps/s':>14s} {'compile s':>9s}  reference ms (agent / cycle)"
    )
    rows = []
    for (mode, links, batch), rounds in times.items():
        agent, _, compile_s = built[(mode, links, batch)]
        ms, step_ms, update_ms = (statistics.median(r[i] for r in rounds) for i in range(3))
        ref_agent, ref_cycle, ref_kind = REFERENCE[links] if batch == 1 else (None, None, "")
        ref = f"{ref_agent} / {ref_cycle} ({ref_kind})" if batch == 1 else ""
        print(
            f"{mode:9s} {links:5d} {TASKS[links]:15s} {agent.substeps:2d} {batch:5d} {ms:9.3f} {step_ms:9.3f} {update_ms:9.3f} "
            f"{1000 * batch / ms:14.0f} {compile_s:9.1f}  {ref}"
        )
        rows.append(
            {
                "mode": mode,
                "links": links,
                "task": TASKS[links],
                "substeps": agent.substeps,
                "batch": batch,
                "ms_per_step": ms,
                "agent_ms": step_ms,
                "update_ms": update_ms,
                "agent_steps_per_s": 1000 * batch / ms,
                "compile_s": compile_s,
                "reference_ms_per_step": ref,
                "reference_agent_ms": ref_agent,
                "reference_cycle_ms": ref_cycle,
            }
        )
    load = {"load_before": load_before, "load_after": os.getloadavg()}  # (1, 5, 15 min): a shared machine's load slows every row
    print(f"load averages {load['load_before']} before, {load['load_after']} after")
    write_results("bench_ie", rows, rounds=args.rounds, steps=args.steps, **load)
    return rows


if __name__ == "__main__":
    main()
