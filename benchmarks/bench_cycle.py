"""Speed of one perception–action cycle, task by task, eager and compiled, beside the reference code (issue 16).

For each task and mode (``eager``, ``compiled``: :meth:`~pcaif.Agent.compile_update`), at batch 1:

* ``update_ms``: one :meth:`~pcaif.Agent.update` (every substep of one plant step: energy, gradient, Euler
  step of beliefs and action) on a fixed observation, nothing else;
* ``step_ms``: one :meth:`~pcaif.Agent.step` on a fixed observation (sensors, input checks, update,
  finiteness check, storing);
* ``cycle_ms``: one cycle of :func:`~pcaif.rollout` (the step and the plant's step, no recording);

and ``agent_steps_per_s`` at a large batch (1024; 256 for the hybrid tasks of issue 15): batch × cycles/s.
Beside them, the reference code's agent and whole-cycle ms (DESIGN.md §5 and §7, measured on a 2-core CPU, one
thread: the paper's code for Chapters 2–4, the authors' hand-derived numpy code for the 23- and 28-link bodies).

Rows: every Chapter 2–3 task as configured (``reach_avoid`` without its posture planner, which is timed
elsewhere), the 23- and 28-link bodies at the numpy reference's work (one Euler step a cycle at the paper's
``Π_e`` 0.75, no ball), the same bodies as configured (4 substeps, ``Π_e`` 3), and ``pick_and_place`` and
``tool_use`` (issue 15). One thread; each figure is the median over ``--rounds`` rounds in which the eager and
the compiled agent are timed in turn (interleaved), so that a change of the machine's load hits both.

    python benchmarks/bench_cycle.py [--steps 200] [--rounds 3] [--tasks tree28 body23] [--quick]

writes ``benchmarks/results/<date>-cpu.json`` (``--quick``: one small task, eager only, a few steps, into
``<date>-cpu-quick.json``: a smoke test of the script).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from dataclasses import dataclass, field

import _results
import torch
from _results import write_results

from pcaif import rollout
from pcaif.progress import showing
from pcaif.runner import build_job, resolve_config
from pcaif.tasks import get_task

BIG_BATCH = 1024  #: the batch of the agent-steps/s figure (issue 16)
HYBRID_BATCH = 256  #: … for the hybrid tasks (issue 15)
WARMUP_STEPS = 5  #: steps before each timing (allocator, caches)
AT_PAPER_WORK = {"integrator.substeps": 1, "ie.pi_extrinsic": 0.75, "obstacles": []}  #: the numpy reference's work


@dataclass
class Row:
    """One benchmarked configuration: a task, its overrides and the reference code's figures (ms)."""

    task: str
    label: str
    overrides: dict = field(default_factory=dict)
    reference_agent_ms: float | None = None  #: the reference code's agent step
    reference_cycle_ms: float | None = None  #: … and its whole cycle (agent, plant, bookkeeping)
    big_batch: int = BIG_BATCH


ROWS = {
    "reach": Row("reach", "1-DoF reach (2.1)", {}, 0.69, 1.04),
    "affordances": Row("affordances", "affordances (2.3)", {}, 2.07, 2.79),
    "ie4": Row("reach_avoid", "4-link IE (3.1), no planner", {"planner.enabled": False}, 2.81, 3.57),
    "deep_reach": Row("deep_reach", "8-link IE tree (3.2)", {}, 5.58, 6.70),
    "two_agents": Row("two_agents", "two agents (3.3)", {}, 14.2, 16.1),
    "tree28": Row("kinematic_tree", "28-link tree at the numpy reference's work", AT_PAPER_WORK, 0.52, 1.08),
    "body23": Row("human_body", "23-link body at the numpy reference's work", AT_PAPER_WORK, 0.39, 0.76),
    "kinematic_tree": Row("kinematic_tree", "kinematic_tree as configured", {}, 0.52, 1.08),
    "human_body": Row("human_body", "human_body as configured", {}, 0.39, 0.76),
    "pick_and_place": Row("pick_and_place", "pick_and_place (4.2)", {}, None, 3.8, HYBRID_BATCH),
    "tool_use": Row("tool_use", "tool_use (4.3)", {}, None, 10.2, HYBRID_BATCH),
}


def build(row: Row, batch: int, compiled: bool):
    """``(agent, plant, compile s)``: the task's agent and plant at ``batch``, compiled and run for its first
    steps (the compilation) when ``compiled``."""
    cfg = resolve_config(row.task, {**row.overrides, "batch_size": batch})
    with showing(False):
        agent, plant = build_job(get_task(row.task)(cfg))
    rollout(agent, plant, 0, seed=cfg.seed, progress=False)  # the plant reset with the task's seed
    start = time.perf_counter()
    if compiled:
        agent.compile_update()
    rollout(agent, plant, WARMUP_STEPS, progress=False, reset=False)
    return agent, plant, time.perf_counter() - start if compiled else 0.0


def time_calls(call, n: int) -> float:
    """ms per call of ``call()``, over ``n`` calls after :data:`WARMUP_STEPS`."""
    for _ in range(WARMUP_STEPS):
        call()
    start = time.perf_counter()
    for _ in range(n):
        call()
    return 1000 * (time.perf_counter() - start) / n


def time_round(agent, plant, steps: int, parts: bool) -> dict[str, float]:
    """One round: ms per update, per agent step (``parts``) and per cycle (the run continues where it was)."""
    out = {}
    if parts:
        obs = plant.last_observation
        inputs, _ = agent.sensors.read(obs)
        beliefs, action = agent.beliefs(), agent.action
        out["update_ms"] = time_calls(lambda: agent.update(inputs, beliefs, action), steps)
        out["step_ms"] = time_calls(lambda: agent.step(obs), steps)
    rollout(agent, plant, WARMUP_STEPS, progress=False, reset=False)
    out["cycle_ms"] = rollout(agent, plant, steps, progress=False, reset=False).ms_per_step
    return out


def has_parts(agent) -> bool:
    """Whether the update and the step can be timed apart (a group's members step one by one)."""
    return hasattr(agent, "sensors") and hasattr(agent, "update")


def measure(row: Row, modes: list[str], batch: int, steps: int, rounds: int) -> dict[str, dict]:
    """``{mode: figures}`` at ``batch``: the medians over ``rounds`` interleaved rounds, and the compile time."""
    built = {mode: build(row, batch, mode == "compiled") for mode in modes}
    times: dict[str, list[dict]] = {mode: [] for mode in modes}
    for _ in range(rounds):
        for mode in modes:
            agent, plant, _ = built[mode]
            times[mode].append(time_round(agent, plant, steps, batch == 1 and has_parts(agent)))
    out = {}
    for mode in modes:
        keys = times[mode][0]
        out[mode] = {k: statistics.median(r[k] for r in times[mode]) for k in keys}
        out[mode]["compile_s"] = built[mode][2]
        out[mode]["substeps"] = built[mode][0].substeps
    return out


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200, help="calls or cycles timed per round at batch 1")
    parser.add_argument("--big-steps", type=int, default=40, help="cycles timed per round at the large batch")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--tasks", nargs="*", choices=list(ROWS), help="only these rows (default: all)")
    parser.add_argument("--eager", action="store_true", help="eager only")
    parser.add_argument("--quick", action="store_true", help="smoke test: reach, eager, batch 1 and 8, a few steps")
    parser.add_argument("--merge", action="store_true", help="keep the stored rows of the rows not measured now")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    names = ["reach"] if args.quick else args.tasks or list(ROWS)
    modes = ["eager"] if args.eager or args.quick else ["eager", "compiled"]
    steps, big_steps, rounds = (5, 5, 1) if args.quick else (args.steps, args.big_steps, args.rounds)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} thread")
    print(
        f"{'row':15s} {'mode':9s} {'K':>2s} {'update ms':>9s} {'step ms':>8s} {'cycle ms':>8s} {'batch':>5s} "
        f"{'agent-steps/s':>13s} {'compile s':>9s}  reference ms (agent / cycle)"
    )
    rows, name_of_results = [], time.strftime("%Y-%m-%d") + ("-cpu-quick" if args.quick else "-cpu")
    kept = kept_rows(name_of_results, set(names)) if args.merge else []
    for name in names:
        row = ROWS[name]
        big = 8 if args.quick else row.big_batch
        load_before = [round(x, 2) for x in os.getloadavg()]
        small, large = measure(row, modes, 1, steps, rounds), measure(row, modes, big, big_steps, rounds)
        load = {"load_before": load_before, "load_after": [round(x, 2) for x in os.getloadavg()]}
        for mode in modes:
            one, many = small[mode], large[mode]
            record = {
                "row": name,
                "task": row.task,
                "label": row.label,
                "overrides": row.overrides,
                "mode": mode,
                "substeps": one["substeps"],
                "update_ms": one.get("update_ms"),
                "step_ms": one.get("step_ms"),
                "cycle_ms": one["cycle_ms"],
                "big_batch": big,
                "agent_steps_per_s": 1000 * big / many["cycle_ms"],
                "compile_s": one["compile_s"] + many["compile_s"],
                "reference_agent_ms": row.reference_agent_ms,
                "reference_cycle_ms": row.reference_cycle_ms,
                **load,  #: the machine's load averages (1, 5, 15 min) around the row: shared machines slow everything
            }
            rows.append(record)
            print(_line(record), flush=True)
        ordered = sorted(kept + rows, key=lambda r: list(ROWS).index(r["row"]))
        write_results(name_of_results, ordered, steps=steps, rounds=rounds)  # after every row: a long run keeps its rows
    return rows


def kept_rows(name: str, measured: set[str]) -> list[dict]:
    """The stored rows of ``results/<name>.json`` not in ``measured``, each with the command that made it."""
    path = _results.RESULTS / f"{name}.json"
    if not path.exists():
        return []
    record = json.loads(path.read_text())
    return [{"command": record["command"], **r} if "command" not in r else r for r in record["rows"] if r["row"] not in measured]


def _ms(value: float | None, digits: int = 3) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def _line(r: dict) -> str:
    ref = f"{_ms(r['reference_agent_ms'], 2)} / {_ms(r['reference_cycle_ms'], 2)}"
    return (
        f"{r['row']:15s} {r['mode']:9s} {r['substeps']:2d} {_ms(r['update_ms']):>9s} {_ms(r['step_ms']):>8s} "
        f"{r['cycle_ms']:8.3f} {r['big_batch']:5d} {r['agent_steps_per_s']:13,.0f} {r['compile_s']:9.1f}  {ref}"
    )


if __name__ == "__main__":
    main()
