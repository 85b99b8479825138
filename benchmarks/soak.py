"""Soak benchmark: every task's own config rolled out for many steps, watching for divergence and belief drift.

    python benchmarks/soak.py [--steps 100000] [--tasks a,b] [--seeds 0] [--every 100] [--set key=value]...

A task runs its YAML config (only ``steps`` and ``seed`` changed, and any ``--set``) through
:func:`pcaif.rollout.rollout` without a :class:`~pcaif.Recorder` (a long run keeps nothing per step). Its
callback samples, every ``--every`` steps, the largest absolute 0th-order belief ``max |μₓ[0]|`` over all
units and batch elements (a discrete agent's beliefs have no orders: all entries of its state and policy
posteriors, which are probabilities, so only a NaN would show), and keeps the first and last free energy.
A :class:`~pcaif.core.errors.DivergenceError` or any other exception ends the task's run; the step it
happened at is reported, and the resident memory before and after the run. Tasks that run their own loop
(``job.trains``, ``job.loops``) are skipped, and tasks whose plant has episodes (``EPISODIC``) are capped at
their own ``steps``. Each row names the commit of the code it imported (``revision``, ``+dirty`` when ``pcaif/``, ``models/``,
``configs/`` or ``train/`` differ from it). Results go to ``benchmarks/results/soak.json``.
"""

from __future__ import annotations

import argparse
import math
import resource
import time
from pathlib import Path

import torch
from _results import revision, write_results

from pcaif.config import parse_overrides
from pcaif.core.errors import DivergenceError
from pcaif.discrete import DiscreteAgent
from pcaif.rollout import Callback, rollout
from pcaif.runner import build_job, default_dtype, resolve_config
from pcaif.tasks import get_task, list_tasks

STEPS = 100_000  #: default soak length
EVERY = 100  #: steps between belief samples
#: tasks whose plant runs fixed-length episodes: capped at the task's own ``steps`` (one episode)
NOT_BELIEFS = ("expected_free_energy",)  #: read-outs of a discrete agent's ``beliefs()`` that are not probabilities
COLUMNS = (
    "task seed steps status failed_step belief_start belief_mid belief_end belief_max belief_max_unit free_energy_final "
    "ms_per_step rss_mb_end"
).split()  #: the printed table's columns
EPISODIC = {"reacher": "Gymnasium Reacher-v5 episodes are 50 steps (autoreset after): capped at the task's own steps"}


def max_belief(agent) -> tuple[float, str]:
    """``(max |0th-order belief|, the unit holding it)`` over all units and batch elements."""
    discrete = isinstance(agent, DiscreteAgent)  # units' μₓ are (B, K, *S); a discrete agent's beliefs are (B, *)
    best, where = -math.inf, ""
    for name, (mu_x, _) in agent.beliefs().items():
        if discrete and name in NOT_BELIEFS:
            continue
        x = mu_x if discrete else mu_x[:, 0]
        value = float(x.detach().abs().amax()) if x.numel() else 0.0
        if not value <= best:  # NaN wins, so that a non-finite belief shows
            best, where = value, name
    return best, where


class SoakWatch(Callback):
    """Samples ``max |μₓ[0]|`` at the start, every ``every`` steps, mid-run and at the last step; keeps the free energy."""

    def __init__(self, steps: int, every: int):
        self.steps, self.every = steps, every
        self.t = -1  #: the last step completed
        self.free_energy_first = self.free_energy_last = math.nan
        self.samples: list[tuple[int, float, str]] = []  #: (step, max |belief|, unit); step -1 is the start

    def on_start(self, agent, plant, obs):
        self.samples.append((-1, *max_belief(agent)))

    def on_step(self, t, out, obs, info, agent):
        self.t = t
        self.free_energy_last = float(out.free_energy.detach().mean())
        if t == 0:
            self.free_energy_first = self.free_energy_last
        if t % self.every == 0 or t == self.steps // 2 or t == self.steps - 1:
            self.samples.append((t, *max_belief(agent)))

    def summary(self) -> dict:
        mid = [s for s in self.samples if s[0] <= self.steps // 2][-1]
        peak = max(self.samples, key=lambda s: math.inf if math.isnan(s[1]) else s[1])
        return {
            "belief_start": self.samples[0][1],
            "belief_mid": mid[1],
            "belief_mid_step": mid[0],
            "belief_end": self.samples[-1][1],
            "belief_end_step": self.samples[-1][0],
            "belief_max": peak[1],
            "belief_max_step": peak[0],
            "belief_max_unit": peak[2],
            "free_energy_first": self.free_energy_first,
            "free_energy_final": self.free_energy_last,
        }


def rss_mb() -> float | None:
    """The process's resident memory now (Linux), in MiB."""
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
    except (OSError, IndexError, ValueError):
        return None
    return pages * resource.getpagesize() / 2**20


def soak(task: str, steps: int, seed: int, every: int, overrides: dict | None = None) -> dict:
    """One task's soak row: ``status`` (``ok``, ``diverged``, ``error``, ``skipped``), where it stopped, the belief samples."""
    row: dict = {"task": task, "seed": seed}
    try:
        cfg = resolve_config(task, {**(overrides or {}), "seed": seed})
        steps = min(steps, cfg.steps) if task in EPISODIC else steps
        row["steps"] = steps
        with default_dtype(cfg.dtype):
            job = get_task(task)(cfg)
            if job.trains or job.loops:
                return row | {"status": "skipped", "note": "runs its own loop (job.trains or job.loops), not a rollout"}
            agent, plant = build_job(job)
    except ImportError as err:
        return row | {"status": "skipped", "note": f"cannot build: {type(err).__name__}: {err}"}
    except Exception as err:  # noqa: BLE001 - a soak reports whatever stopped the run
        return row | {"status": "error", "failed_step": None, "error": f"build: {type(err).__name__}: {err}"}
    if task in EPISODIC:
        row["note"] = EPISODIC[task]
    agent.to(cfg.device)
    if cfg.compile:
        agent.compile_update()
    watch, rss, started = SoakWatch(steps, every), rss_mb(), time.perf_counter()
    with default_dtype(cfg.dtype):
        try:
            rollout(agent, plant, steps, seed=seed, callbacks=[watch], progress=False)
            row |= {"status": "ok", "failed_step": None}
        except DivergenceError as err:
            row |= {"status": "diverged", "failed_step": watch.t + 1, "error": str(err)}
        except Exception as err:  # noqa: BLE001 - a soak reports whatever stopped the run
            row |= {"status": "error", "failed_step": watch.t + 1, "error": f"{type(err).__name__}: {err}"}
    if watch.t < steps - 1:  # the belief after the failed step is the one before it (the agent is left unchanged)
        watch.samples.append((watch.t, *max_belief(agent)))
    wall = time.perf_counter() - started
    timing = {"wall_s": round(wall, 2), "ms_per_step": round(1000 * wall / max(watch.t + 1, 1), 3)}
    return row | watch.summary() | timing | {"rss_mb_start": rss, "rss_mb_end": rss_mb()}


def fmt(value) -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def table(rows: list[dict]) -> str:
    lines = [" | ".join(COLUMNS), " | ".join("---" for _ in COLUMNS)]
    lines += [" | ".join(fmt(r.get(k)) for k in COLUMNS) + (f"  ({r['note']})" if r.get("note") else "") for r in rows]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=STEPS)
    parser.add_argument("--tasks", help="comma-separated task names (default: every registered task)")
    parser.add_argument("--seeds", default="0", help="comma-separated seeds")
    parser.add_argument("--every", type=int, default=EVERY, help="steps between belief samples")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a config override for every task")
    args = parser.parse_args(argv)
    overrides = parse_overrides(args.set)
    torch.set_num_threads(1)
    tasks = args.tasks.split(",") if args.tasks else list(list_tasks())
    rows, code = [], revision()
    for task in tasks:
        for seed in (int(s) for s in args.seeds.split(",")):
            rows.append(soak(task, args.steps, seed, args.every, overrides) | {"revision": code})
            print(table(rows[-1:]).splitlines()[-1], flush=True)
    print(table(rows))
    write_results("soak", rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
