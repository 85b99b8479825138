"""The README's tables of measured figures, generated from ``benchmarks/results/*.json``.

    python benchmarks/tables.py            # print every table
    python benchmarks/tables.py --write    # put them into README.md (between their markers)
    python benchmarks/tables.py --check    # exit 1 if README.md's tables differ

* ``tasks``: each task's headline figures at seeds 0, 1 and 2 (float32, its default config, from
  ``check_metrics.py``), beside the paper's reference code as measured in the design notes;
* ``run_times``: how long each task takes as configured (``run_times.py``), with the machine's load;
* ``bench_affordances``, ``bench_ie``, ``bench_discrete``: what those scripts measured, with their command,
  machine and date;
* ``bench_cycle``: ``bench_cycle.py``'s newest ``<date>-cpu.json``, each row beside the reference code's figures.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
README = ROOT / "README.md"

#: task → (its headline metrics, the reference code's figures)
ROWS = {
    "reach": (["steps_to_1deg", "final_error_deg"], "step 57, 0.002°"),
    "track": (["mean_abs_lag_deg"], "9.3°"),
    "affordances": (["ball_touched_step", "mean_hand_square_dist_last50"], "step ~93, ~51"),
    "learn_kinematics": (["length_error_rel_max", "position_error_rel"], "—"),
    "reach_avoid": (["steps_to_reach", "final_error", "min_clearance"], "step 223, 0.02, 73"),
    "random_reach": (["success_rate", "mean_steps_to_reach"], "95–100 %, ~150–190 steps"),
    "keep_orientation": (["final_error", "max_orientation_error_deg"], "—"),
    "linear_motion": (["rms_path_error_rel", "path_travelled"], "—"),
    "circular_motion": (["rms_path_error_rel", "path_travelled"], "—"),
    "deep_reach": (["steps_to_reach", "final_error"], "step 628, 8.4"),
    "human_body": (["steps_to_reach", "final_error", "min_clearance"], "step 3225"),
    "kinematic_tree": (["steps_to_reach", "final_error"], "step 4608"),
    "two_agents": (["min_dist_a", "min_dist_b"], "45, 58"),
    "depth_estimation": (["depth_error_rel", "steps_to_converge"], "—"),
    "dynamic_inference": (["accuracy"], "comparison disabled"),
    "sequence": (["success", "replans"], "2/5 (hybrid pick and place)"),
    "tmaze": (["cue_then_reward_arm_fraction", "reward_rate"], "—"),
    "pick_and_place": (["placed", "median_steps_to_pick", "median_steps_to_place"], "7/10 picked (seed 0 at 446), none placed"),
    "tool_use": (
        ["reached", "median_steps_to_ball", "median_tip_ball_dist_last500", "max_tool_length_error_rel"],
        "grasped in 1/4 (step 5465), tip never within 30",
    ),
}
SEEDS = (0, 1, 2)


def fmt(value) -> str:
    if isinstance(value, int):
        return str(value)
    if abs(value) >= 100:
        return f"{value:.0f}"
    if abs(value) >= 0.1 or value == 0:
        return f"{value:.2f}"
    return f"{value:.2g}"


def _load(name: str) -> dict:
    return json.loads((RESULTS / f"{name}.json").read_text())


def _source(record: dict) -> str:
    return f"`{record['command']}` ({record['machine']}, torch {record['torch']}, {record['date']})"


def tasks() -> str:
    runs = _load("task_metrics")["float32"]
    lines = ["| task | metric | seed 0 | seed 1 | seed 2 | reference |", "| --- | --- | --- | --- | --- | --- |"]
    for task, (keys, reference) in ROWS.items():
        values = [runs[f"{task}/seed{s}"] for s in SEEDS]
        cells = [" / ".join(fmt(v[k]) for k in keys) for v in values]
        lines.append(f"| `{task}` | {' / '.join(f'`{k}`' for k in keys)} | {' | '.join(cells)} | {reference} |")
    return "\n".join(lines)


def bench_affordances() -> str:
    record = _load("bench_affordances")
    lines = [_source(record), "", "| mode | batch | ms/step | agent-steps/s | compile s |", "| --- | --- | --- | --- | --- |"]
    for r in record["rows"]:
        lines.append(
            f"| {r['mode']} | {r['batch']} | {r['ms_per_step']:.2f} | {r['agent_steps_per_s']:,.0f} | {r['compile_s']:.1f} |"
        )
    return "\n".join(lines)


def bench_ie() -> str:
    record = _load("bench_ie")
    head = (
        "| mode | links (task) | ms/step (b=1) | agent ms (b=1) | update ms (b=1) | agent-steps/s (b=1024) | reference ms/step |"
    )
    lines = [_source(record), "", head, "| --- | --- | --- | --- | --- | --- | --- |"]
    rows = {(r["mode"], r["links"], r["batch"]): r for r in record["rows"]}
    for (mode, links, batch), r in rows.items():
        if batch != 1:
            continue
        big = rows.get((mode, links, 1024))
        steps = f"{big['agent_steps_per_s']:,.0f}" if big else "—"
        lines.append(
            f"| {mode} | {links} (`{r['task']}`) | {r['ms_per_step']:.2f} | {r['agent_ms']:.2f} | {r['update_ms']:.3f} | {steps} | "
            f"{r['reference_ms_per_step']} |"
        )
    return "\n".join(lines)


def _latest_cpu_cycle() -> dict:
    """The newest ``<date>-cpu.json`` of ``bench_cycle.py``."""
    paths = sorted(RESULTS.glob("[0-9][0-9][0-9][0-9]-[0-9][0-9]-[0-9][0-9]-cpu.json"))
    return json.loads(paths[-1].read_text())


def bench_cycle() -> str:
    record = _latest_cpu_cycle()
    head = (
        "| task | K | mode | update ms | step ms | cycle ms | speed-up over the reference cycle | agent-steps/s (batch) "
        "| compile s | reference ms (agent / cycle) |"
    )
    lines = [_source(record), "", head, "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    earlier: list[str] = []  # the commands of rows kept from an earlier run (bench_cycle.py --merge)
    for r in record["rows"]:
        mark = ""
        if "command" in r:
            earlier += [r["command"]] if r["command"] not in earlier else []
            mark = f" [{earlier.index(r['command']) + 1}]"
        ref_agent, ref_cycle = r["reference_agent_ms"], r["reference_cycle_ms"]
        parts = [f"{r[k]:.3f}" if r[k] is not None else "—" for k in ("update_ms", "step_ms", "cycle_ms")]
        speedup = f"{ref_cycle / r['cycle_ms']:.1f}×" if ref_cycle else "—"
        ref = f"{ref_agent if ref_agent is not None else '—'} / {ref_cycle}"
        lines.append(
            f"| {r['label']}{mark} | {r['substeps']} | {r['mode']} | {' | '.join(parts)} | {speedup} | "
            f"{r['agent_steps_per_s']:,.0f} ({r['big_batch']}) | {r['compile_s']:.0f} | {ref} |"
        )
    lines += [""] * bool(earlier) + [f"[{i}] measured by `{command}`" for i, command in enumerate(earlier, 1)]
    return "\n".join(lines)


def bench_discrete() -> str:
    record = _load("bench_discrete")
    head = "| world | horizon (policies) | batch | pcaif eager | pcaif compiled | pymdp (jit) |"
    lines = [_source(record), "", head, "| --- | --- | --- | --- | --- | --- |"]
    for r in record["rows"]:
        cells = [f"{r[k]:,.0f}" if r.get(k) else "—" for k in ("pcaif", "pcaif_compiled", "pymdp")]
        lines.append(f"| {r['world']} | {r['horizon']} ({r['policies']}) | {r['batch']} | {' | '.join(cells)} |")
    return "\n".join(lines)


def _seconds(value: float) -> str:
    return f"{value:.0f}" if value >= 10 else f"{value:.1f}"


def run_times() -> str:
    record = _load("run_times")
    loads = [record[k].rpartition("load average:")[2].strip() for k in ("uptime_before", "uptime_after")]
    lines = [
        f"{_source(record)}; load averages (1, 5, 15 min) {loads[0]} at the start and {loads[1]} at the end",
        "",
        "| task | steps × batch | run time (s) | of which in the run (`wall_s`) | ms/step | load before (1 min) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    earlier: list[str] = []  # the commands of rows kept from earlier runs (run_times.py --merge)
    for r in record["rows"]:
        mark = ""
        if "command" in r:
            start, end = (u.rpartition("load average:")[2].strip() for u in r["uptime"])
            source = f"`{r['command']}` ({r['date']}; load averages {start} at the start, {end} at the end)"
            earlier += [source] if source not in earlier else []
            mark = f" [{earlier.index(source) + 1}]"
        if "error" in r:
            lines.append(f"| `{r['task']}`{mark} | — | failed: {r['error']} | — | — | {r['load_before'][0]:.1f} |")
            continue
        size = f"{r['steps']} × {r['bodies']} bodies" if "bodies" in r else f"{r['steps']} × {r['batch_size']}"
        ms = f"{r['ms_per_step']:.2f}" if "ms_per_step" in r else "—"
        cells = [size, _seconds(r["command_s"]), _seconds(r["wall_s"]), ms, f"{r['load_before'][0]:.1f}"]
        lines.append(f"| `{r['task']}`{mark} | {' | '.join(cells)} |")
    lines += [""] * bool(earlier) + [f"[{i}] measured by {source}" for i, source in enumerate(earlier, 1)]
    return "\n".join(lines)


TABLES = {
    "tasks": tasks,
    "run_times": run_times,
    "bench_affordances": bench_affordances,
    "bench_ie": bench_ie,
    "bench_cycle": bench_cycle,
    "bench_discrete": bench_discrete,
}


def markers(name: str) -> tuple[str, str]:
    return f"<!-- table {name}: begin -->", f"<!-- table {name}: end -->"


def readme_table(text: str, name: str) -> str:
    """The table ``name`` as it stands in the README's text."""
    begin, end = markers(name)
    return text.split(begin, 1)[1].split(end, 1)[0].strip()


def with_tables(text: str) -> str:
    """``text`` with every table replaced by a freshly generated one."""
    for name, make in TABLES.items():
        begin, end = markers(name)
        head, rest = text.split(begin, 1)
        text = f"{head}{begin}\n{make()}\n{end}{rest.split(end, 1)[1]}"
    return text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--check", action="store_true", help="compare with README.md instead of printing")
    group.add_argument("--write", action="store_true", help="write the tables into README.md")
    args = parser.parse_args(argv)
    text = README.read_text()
    if args.write:
        README.write_text(with_tables(text))
        return 0
    if not args.check:
        print("\n\n".join(make() for make in TABLES.values()))
        return 0
    stale = [name for name, make in TABLES.items() if readme_table(text, name) != make()]
    print(
        f"README tables differ: {', '.join(stale)}; run benchmarks/tables.py --write" if stale else "README tables are up to date"
    )
    return 1 if stale else 0


if __name__ == "__main__":
    sys.exit(main())
