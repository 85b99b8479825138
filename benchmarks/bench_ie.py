"""Cost of one step of an IE-hierarchy agent as the body grows (level-parallel energy, DESIGN.md §3).

Chains of 4, 8, 23 and 28 links reaching one target with the last link; one perception–action cycle
(sensors, one autograd step of the whole hierarchy, plant step), after warm-up, 2-core CPU.

    python benchmarks/bench_ie.py [--steps 200] [--compile]
"""

from __future__ import annotations

import argparse

import torch
from _timing import time_rollout

from models._ie import IEArmConfig, build_ie_arm

SIZES = (4, 8, 23, 28)
REFERENCE = {8: "6.0 (autograd, 8-DoF + fingers)", 28: "0.35 (hand-derived numpy, 28-DoF tree)"}


def config(links: int, batch: int) -> IEArmConfig:
    lengths = [500.0 / links] * links
    cfg = IEArmConfig(lengths=lengths, init_deg=[90.0] + [0.0] * (links - 1), batch_size=batch)
    cfg.targets = [{"name": "target", "start": [250.0, 250.0], "link": -1}]
    return cfg


def measure(links: int, batch: int, steps: int, compiled: bool) -> tuple[float, float]:
    agent, plant, _ = build_ie_arm(config(links, batch))
    return time_rollout(agent, plant, steps, compiled)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--compile", action="store_true", help="also measure the compiled update")
    args = parser.parse_args(argv)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads")
    print(f"{'mode':9s} {'links':>5s} {'batch':>5s} {'ms/step':>9s} {'agent-steps/s':>14s} {'compile s':>9s}  reference ms/step")
    for compiled in [False, True] if args.compile else [False]:
        for links in SIZES:
            for batch in (1, 1024):
                ms, compile_s = measure(links, batch, args.steps, compiled)
                mode = "compiled" if compiled else "eager"
                ref = REFERENCE.get(links, "") if batch == 1 else ""
                print(f"{mode:9s} {links:5d} {batch:5d} {ms:9.3f} {1000 * batch / ms:14.0f} {compile_s:9.1f}  {ref}")


if __name__ == "__main__":
    main()
