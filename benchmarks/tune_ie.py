"""Seeded random search over the IE-arm settings on ``random_reach`` (how ``IEArmConfig``'s defaults were found).

Each trial draws ten settings log-uniformly from ``SPACE`` (and ``link_orders`` from {1, 2}), runs
``random_reach`` (a batch of trials in one call) and prints one JSON line with the settings, the
success rate, the mean steps to reach and a score ``success_rate − 0.001 · mean_steps``; a run that
diverges scores −1. The defaults came from trial 57 of ``python benchmarks/tune_ie.py --seed 2``
(best: 95 % in 400 steps, mean 221 steps; 100 % in 600 steps).

    python benchmarks/tune_ie.py [--seed S] [--trials N] [--steps T] [--set key=value ...]
"""

from __future__ import annotations

import argparse
import json
import math
import random

import torch

from pcaif.runner import record_task

SPACE = {
    "length_unit": (60, 250),
    "pi_extrinsic": (0.1, 1.5),
    "pi_vision": (0.005, 0.5),
    "pi_proprio": (0.3, 3),
    "pi_proprio_vel": (0.03, 1.5),
    "attractor_gain": (0.2, 2),
    "pi_dynamics": (0.3, 3),
    "dt_action": (0.5, 4),
    "pi_dynamics_free": (0.003, 0.3),
    "pi_dynamics_orientation": (0.003, 0.3),
}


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
    import yaml

    fixed = {k: yaml.safe_load(v) for k, v in (item.split("=", 1) for item in args.set)}
    torch.set_num_threads(1)
    rng = random.Random(args.seed)
    for _ in range(args.trials):
        settings = {k: round(math.exp(rng.uniform(math.log(a), math.log(b))), 4) for k, (a, b) in SPACE.items()}
        settings["link_orders"] = rng.choice([1, 2])
        settings.update(fixed, steps=args.steps)
        try:
            m = trial(settings)
            score = m["success_rate"] - 0.001 * (m["mean_steps_to_reach"] if m["mean_steps_to_reach"] > 0 else args.steps)
        except Exception as exc:  # a diverging setting is a result of the search, not an error of it
            m, score = {"error": str(exc)[:80]}, -1.0
        print(json.dumps({"score": round(score, 3), **m, "settings": settings}), flush=True)


if __name__ == "__main__":
    main()
