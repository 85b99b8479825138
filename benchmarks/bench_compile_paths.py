"""The compiled update by the private path (``make_fx`` + ``torch._inductor.compile``) and by public ``torch.compile``.

``compile_update`` traces the update with ``make_fx`` into one graph of tensor ops (its autograd call
included) and hands it to ``torch._inductor.compile``. The public alternative is ``torch.compile`` of the
same update function (``UpdateFunction``, one plant step at the agent's step sizes): by default dynamo breaks
the graph at ``torch.autograd.grad`` (``fullgraph=False``: the pieces are compiled, autograd runs between
them); with ``torch._dynamo.config.trace_autograd_ops`` it traces the gradient too (``fullgraph=True``).
Per row of ``bench_cycle.py`` at batch 1: the compile time (the first call) and the ms per update call,
the medians of interleaved rounds, one thread. ``torch.export`` is not measured: it exports a forward
module and has no place for the update's ``torch.autograd.grad`` (the same graph break).

    python benchmarks/bench_compile_paths.py [--rows reach tree28] [--calls 300] [--rounds 5]

writes ``benchmarks/results/compile_paths.json``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
from _results import write_results
from bench_cycle import ROWS, build


def public_update(agent, plant, fullgraph: bool):
    """``update(inputs, beliefs, action)``: ``torch.compile`` of the agent's update function at its step
    sizes, and its compile time (the first call)."""
    fn, sizes = agent.update_function(), agent.step_sizes()
    torch._dynamo.reset()
    torch._dynamo.config.trace_autograd_ops = fullgraph
    compiled = torch.compile(lambda b, i, a: fn(b, i, a, sizes), fullgraph=fullgraph, dynamic=False)

    def update(inputs, beliefs, action):
        with torch.no_grad():
            return compiled(beliefs, inputs, action)

    inputs, _ = agent.sensors.read(plant.last_observation)
    start = time.perf_counter()
    update(inputs, agent.beliefs(), agent.action)
    return update, time.perf_counter() - start


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", nargs="*", default=["reach", "tree28"], choices=list(ROWS))
    parser.add_argument("--calls", type=int, default=300)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    rows = []
    trace_autograd_ops = torch._dynamo.config.trace_autograd_ops
    try:
        for name in args.rows:
            rows += measure(name, args.calls, args.rounds)
    finally:
        torch._dynamo.config.trace_autograd_ops = trace_autograd_ops
    write_results("compile_paths", rows)
    return rows


def measure(name: str, calls: int, rounds: int) -> list[dict]:
    row = ROWS[name]
    agent, plant, private_s = build(row, 1, True)  # make_fx + torch._inductor.compile
    paths = {"private (make_fx + torch._inductor.compile)": (agent, plant, agent.update, private_s)}
    for fullgraph in (False, True):
        other, other_plant, _ = build(row, 1, False)
        update, seconds = public_update(other, other_plant, fullgraph)
        label = "torch.compile, trace_autograd_ops" if fullgraph else "torch.compile (graph break at autograd.grad)"
        paths[label] = (other, other_plant, update, seconds)
    times: dict[str, list[float]] = {label: [] for label in paths}
    for _ in range(rounds):
        for label, (target, target_plant, update, _) in paths.items():
            inputs, _ = target.sensors.read(target_plant.last_observation)
            beliefs, action = target.beliefs(), target.action
            for _ in range(20):
                update(inputs, beliefs, action)
            start = time.perf_counter()
            for _ in range(calls):
                update(inputs, beliefs, action)
            times[label].append(1000 * (time.perf_counter() - start) / calls)
    out = []
    for label, (*_, seconds) in paths.items():
        out.append({"row": name, "path": label, "compile_s": seconds, "update_ms": statistics.median(times[label])})
        print(f"{name:10s} {label:48s} compile {seconds:6.1f} s  update {out[-1]['update_ms']:.4f} ms", flush=True)
    return out


if __name__ == "__main__":
    main()
