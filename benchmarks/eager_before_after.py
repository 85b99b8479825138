"""The eager update, step and cycle of the Chapter 2–3 tasks at two revisions of the code, side by side (issue 16).

Each revision is unpacked with ``git archive`` into a temporary folder; each of ``--rounds`` rounds runs one fresh
process per revision in turn (interleaved, so that a change of a shared machine's load hits both alike), which
builds every row of :data:`bench_cycle.ROWS` asked for at batch 1, eagerly, and times it as
``bench_cycle.time_round`` does (``update_ms``, ``step_ms``, ``cycle_ms``; one thread), by the wall clock and by
the timing thread's CPU time (``*_cpu_ms``: on a shared machine the wall clock also counts the time the process
waits for a core, the CPU time does not). Each figure is the median over the rounds; ``ratio`` is the base's over
the head's.

    python benchmarks/eager_before_after.py --base 0ca53ca [--head HEAD] [--rounds 5] [--steps 200]

writes ``benchmarks/results/eager_before_after.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

from _results import write_results

ROOT = Path(__file__).resolve().parent.parent
#: the Chapter 2–3 rows of bench_cycle.py that the issue's eager goals name
ROWS = ["reach", "affordances", "ie4", "deep_reach", "two_agents", "tree28", "body23"]


def child(rows: list[str], steps: int) -> None:
    """In a fresh process whose ``pcaif`` is the revision's: time the rows, print one JSON line."""
    import bench_cycle as bc
    import torch

    torch.set_num_threads(1)
    out = {}
    for name in rows:
        agent, plant, _ = bc.build(bc.ROWS[name], 1, False)
        out[name] = time_round(bc, agent, plant, steps)
    print(json.dumps(out))


def time_round(bc, agent, plant, steps: int) -> dict[str, float]:
    """``bench_cycle.time_round``'s figures, each by the wall clock (``<part>_ms``) and the thread's CPU time (``<part>_cpu_ms``)."""
    from pcaif import rollout

    out = {}
    if bc.has_parts(agent):
        obs = plant.last_observation
        inputs, _ = agent.sensors.read(obs)
        beliefs, action = agent.beliefs(), agent.action
        out |= _timed("update", lambda: agent.update(inputs, beliefs, action), steps, bc.WARMUP_STEPS)
        out |= _timed("step", lambda: agent.step(obs), steps, bc.WARMUP_STEPS)
    rollout(agent, plant, bc.WARMUP_STEPS, progress=False, reset=False)
    cpu = time.thread_time()
    out["cycle_ms"] = rollout(agent, plant, steps, progress=False, reset=False).ms_per_step
    out["cycle_cpu_ms"] = 1000 * (time.thread_time() - cpu) / steps
    return out


def _timed(part: str, call, n: int, warmup: int) -> dict[str, float]:
    for _ in range(warmup):
        call()
    wall, cpu = time.perf_counter(), time.thread_time()
    for _ in range(n):
        call()
    return {f"{part}_ms": 1000 * (time.perf_counter() - wall) / n, f"{part}_cpu_ms": 1000 * (time.thread_time() - cpu) / n}


def unpack(rev: str, folder: Path) -> str:
    """The revision's tree in ``folder``; returns its full hash."""
    commit = subprocess.run(["git", "-C", ROOT, "rev-parse", rev], check=True, capture_output=True, text=True).stdout.strip()
    archive = subprocess.run(["git", "-C", ROOT, "archive", commit], check=True, capture_output=True).stdout
    with tempfile.TemporaryFile() as f:
        f.write(archive)
        f.seek(0)
        with tarfile.open(fileobj=f) as tar:
            tar.extractall(folder, filter="data")
    return commit


def run_child(tree: Path, rows: list[str], steps: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree), "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, __file__, "--child", ",".join(rows), "--steps", str(steps)]
    done = subprocess.run(cmd, env=env, cwd=tempfile.gettempdir(), check=True, capture_output=True, text=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", required=False, help="the revision before")
    parser.add_argument("--head", default="HEAD", help="the revision after (default HEAD)")
    parser.add_argument("--rows", default=",".join(ROWS))
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        return child(args.child.split(","), args.steps)
    if not args.base:
        parser.error("--base is required")
    import torch

    torch.set_num_threads(1)  # as the timing processes (the results' "threads")
    rows = args.rows.split(",")
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        trees = {which: Path(tmp, which) for which in ("base", "head")}
        commits = {which: unpack(rev, trees[which]) for which, rev in (("base", args.base), ("head", args.head))}
        times: dict[str, list[dict]] = {"base": [], "head": []}
        for _ in range(args.rounds):
            for which in ("base", "head"):
                times[which].append(run_child(trees[which], rows, args.steps))
    out = []
    print(f"base {commits['base'][:10]}, head {commits['head'][:10]}: medians of {args.rounds} interleaved rounds, one thread")
    print("(*_cpu_ms: the timing thread's CPU time; the wall clock also counts waiting for a core)")
    for name in rows:
        record = {"row": name}
        for key in times["base"][0][name]:
            base, head = (statistics.median(r[name][key] for r in times[which]) for which in ("base", "head"))
            record |= {f"{key}_base": base, f"{key}_head": head, f"{key}_ratio": base / head}
            print(f"{name:12s} {key:9s} {base:8.3f} -> {head:8.3f} ms  ({base / head:.2f}x)")
        out.append(record)
    load = {"load_before": load_before, "load_after": os.getloadavg()}
    write_results("eager_before_after", out, base=commits["base"], head=commits["head"], rounds=args.rounds, **load)
    return out


if __name__ == "__main__":
    main()
