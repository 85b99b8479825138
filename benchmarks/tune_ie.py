"""Seeded random search over the IE-arm settings on ``random_reach`` (the precisions of ``pcaif.bodies``).

Each trial draws ten settings log-uniformly from ``SPACE`` (and ``ie.link_orders`` from {1, 2}), runs
``random_reach`` (a batch of trials in one call, over its own YAML) and prints one JSON line with the
settings, the success rate, the mean steps to reach and a score ``success_rate − 0.001 · mean_steps``;
a run that diverges scores −1.

    python benchmarks/tune_ie.py [--seed S] [--trials N] [--steps T] [--set key=value ...]
"""

from __future__ import annotations

import argparse
import json
import math
import random

import torch

from pcaif.config import parse_overrides
from pcaif.runner import record_task

SPACE = {
    "body.length_unit": (60, 250),
    "ie.pi_extrinsic": (0.1, 1.5),
    "vision.pi_links": (0.005, 0.5),
    "proprio.pi": (0.3, 3),
    "proprio.pi_vel": (0.03, 1.5),
    "attractor.gain": (0.2, 2),
    "attractor.pi": (0.3, 3),
    "proprio.dt_action": (0.5, 4),
    "attractor.pi_free": (0.003, 0.3),
    "attractor.pi_orientation": (0.003, 0.3),
}


def flatten(tree: dict, prefix: str = ""):
    """``{"a": {"b": 1}}`` → ``("a.b", 1)`` pairs."""
    for key, value in tree.items():
        yield from flatten(value, f"{prefix}{key}.") if isinstance(value, dict) else [(f"{prefix}{key}", value)]


def trial(settings: dict) -> dict:
    job, data = record_task("random_reach", settings)
    return job.metrics(data)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--trials", type=int, default=50)
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="fixed settings (YAML values)")
    args = parser.parse_args()
    fixed = dict(flatten(parse_overrides(args.set)))
    torch.set_num_threads(1)
    rng = random.Random(args.seed)
    for _ in range(args.trials):
        settings = {k: round(math.exp(rng.uniform(math.log(a), math.log(b))), 4) for k, (a, b) in SPACE.items()}
        settings["ie.link_orders"] = rng.choice([1, 2])
        settings.update(fixed, steps=args.steps)  # dotted keys: a fixed key replaces only itself
        try:
            m = trial(settings)
            score = m["success_rate"] - 0.001 * (m["mean_steps_to_reach"] if m["mean_steps_to_reach"] > 0 else args.steps)
        except Exception as exc:  # a diverging setting is a result of the search, not an error of it
            m, score = {"error": str(exc)[:80]}, -1.0
        print(json.dumps({"score": round(score, 3), **m, "settings": settings}), flush=True)


if __name__ == "__main__":
    main()
