"""Reacher-v5's classical baseline (IK + joint-space PD, ``models/reacher/baseline.py``): tuned on seeds 0–9, reported on 100–199.

``--tune`` runs a seeded random local search (a (1 + λ) evolution strategy) over the log of the six constants,
``kp``, ``kd`` and ``max_action`` of each joint, scored by the mean return on the tuning seeds alone, starting from
hand-set gains (``START``); each generation draws ``--population`` candidates around the best so far and shrinks
the step by ``SHRINK`` when none is better. The tuned constants are rounded to three significant digits, and the
rounded controller is what is reported. Without ``--tune`` the controller's defaults (the constants that
``--tune`` found, written there by hand) are reported. A do-nothing controller (zero actions) is reported beside
it on the same episodes. Every episode is seeded (gymnasium's ``reset(seed=...)``) and the search draws from its own
``numpy.random.Generator(--search-seed)``.

    python benchmarks/reacher_baseline.py [--tune] [--generations 15] [--population 48] [--search-seed 0]
"""

from __future__ import annotations

import argparse
import time

import gymnasium  # noqa: F401  (imported before the first timed run, which would otherwise pay for it)
import numpy as np
from _results import write_results

from models.reacher.baseline import IKPDController, run_episodes

TUNING_SEEDS = tuple(range(10))
REPORT_SEEDS = tuple(range(100, 200))
SPLITS = (("tuning", TUNING_SEEDS), ("report", REPORT_SEEDS))
START = IKPDController(kp=(0.1, 0.1), kd=(0.02, 0.02), max_action=(1.0, 1.0))  #: ω_n = √(200·0.1) ≈ 4.5 rad/s, ζ ≈ 0.5
STEP = 0.5  #: the search's first step (std of the log-constants' perturbation)
SHRINK = 0.7  #: its step's factor after a generation with no better candidate
TIMED_BATCH = 100  #: observations in one timed controller call


def _constants(c: IKPDController) -> np.ndarray:
    return np.array([*c.kp, *c.kd, *c.max_action], dtype=float)  # (6,)


def _controller(p: np.ndarray) -> IKPDController:
    """From constants ``(6,)`` (one controller, as tuples) or ``(B, 6)`` (one a batch row)."""
    if p.ndim == 1:
        return IKPDController(kp=tuple(p[0:2].tolist()), kd=tuple(p[2:4].tolist()), max_action=tuple(p[4:6].tolist()))
    return IKPDController(kp=p[:, 0:2], kd=p[:, 2:4], max_action=p[:, 4:6])


def evaluate(p: np.ndarray, seeds) -> np.ndarray:
    """Returns ``(K, S)`` of the ``K`` constant sets ``p`` ``(K, 6)`` on the ``S`` seeds, in one vector env."""
    seeds = list(seeds)
    returns = run_episodes(_controller(np.repeat(p, len(seeds), axis=0)), seeds * len(p))["returns"]
    return np.asarray(returns).reshape(len(p), len(seeds))


def tune(seeds, generations: int, population: int, rng: np.random.Generator) -> np.ndarray:
    """The constants ``(6,)`` of the best mean return on ``seeds`` that the search found."""
    x, step = np.log(_constants(START)), STEP
    best = evaluate(np.exp(x)[None], seeds).mean()
    for g in range(generations):
        z = x + step * rng.standard_normal((population, len(x)))
        z[:, 4:] = np.minimum(z[:, 4:], 0.0)  # max_action ≤ 1, the action bound
        scores = evaluate(np.exp(z), seeds).mean(axis=1)
        i = int(np.argmax(scores))
        if scores[i] > best:
            x, best = z[i], scores[i]
        else:
            step *= SHRINK
        print(f"generation {g:2d}: step {step:.3f}, best mean return {best:.4f}, constants {np.round(np.exp(x), 4).tolist()}")
    return np.exp(x)


def round_significant(x: np.ndarray, digits: int = 3) -> np.ndarray:
    return np.array([float(f"{v:.{digits - 1}e}") for v in x])


def summarize(name: str, controller, split: str, seeds) -> dict:
    start = time.perf_counter()
    r = run_episodes(controller, seeds)
    seconds = time.perf_counter() - start
    returns = np.asarray(r["returns"])
    return {
        "controller": name,
        "seeds": f"{split} {seeds[0]}–{seeds[-1]}",
        "episodes": len(seeds),
        "mean_return": r["mean_return"],
        "std_return": float(returns.std()),
        "mean_final_distance": r["mean_final_distance"],
        "seconds": seconds,
    }


def zero_action(obs: np.ndarray) -> np.ndarray:
    """The do-nothing controller: ``(B, 10)`` → zeros ``(B, 2)``."""
    return np.zeros((len(obs), 2))


def time_controller(controller, calls: int = 200) -> float:
    """µs per call of ``controller`` on a batch of ``TIMED_BATCH`` random observations."""
    rng = np.random.default_rng(0)
    q, target = rng.uniform(-np.pi, np.pi, (TIMED_BATCH, 2)), rng.uniform(-0.2, 0.2, (TIMED_BATCH, 2))
    obs = np.concatenate([np.cos(q), np.sin(q), target, rng.normal(size=(TIMED_BATCH, 2)), np.zeros((TIMED_BATCH, 2))], axis=1)
    start = time.perf_counter()
    for _ in range(calls):
        controller(obs)
    return 1e6 * (time.perf_counter() - start) / calls


def print_table(rows: list[dict]) -> None:
    print(f"{'controller':12s} {'seeds':16s} {'episodes':>8s} {'mean return':>12s} {'std':>7s} {'final dist (m)':>15s} {'s':>6s}")
    for r in rows:
        print(
            f"{r['controller']:12s} {r['seeds']:16s} {r['episodes']:8d} {r['mean_return']:12.4f} {r['std_return']:7.4f}"
            f" {r['mean_final_distance']:15.5f} {r['seconds']:6.2f}"
        )


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tune", action="store_true", help="tune the constants on the tuning seeds first")
    parser.add_argument("--generations", type=int, default=15)
    parser.add_argument("--population", type=int, default=48)
    parser.add_argument("--search-seed", type=int, default=0)
    args = parser.parse_args(argv)
    controller, tune_s = IKPDController(), 0.0
    if args.tune:
        start = time.perf_counter()
        found = tune(TUNING_SEEDS, args.generations, args.population, np.random.default_rng(args.search_seed))
        tune_s = time.perf_counter() - start
        controller = _controller(round_significant(found))
        print(f"tuned in {tune_s:.1f} s; the defaults are {'' if controller == IKPDController() else 'NOT '}these constants")
    constants = {"kp": list(controller.kp), "kd": list(controller.kd), "max_action": list(controller.max_action)}
    print(f"IKPDController({', '.join(f'{k}={tuple(v)}' for k, v in constants.items())})")
    ours = {"constants": constants, "tune_seconds": tune_s, "controller_us_per_call": time_controller(controller)}
    rows = [summarize("ik_pd", controller, split, seeds) | ours for split, seeds in SPLITS]
    rows += [summarize("zero_action", zero_action, split, seeds) for split, seeds in SPLITS]
    print_table(rows)
    print(f"controller: {ours['controller_us_per_call']:.0f} µs per call on a batch of {TIMED_BATCH}")
    write_results("reacher_baseline", rows)
    return rows


if __name__ == "__main__":
    main()
