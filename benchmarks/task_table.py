"""The README's task table, generated from ``benchmarks/results/task_metrics.json`` (written by ``check_metrics.py``).

    python benchmarks/task_table.py            # print the table
    python benchmarks/task_table.py --check    # exit 1 if README.md's table differs

Each row gives a task's headline figures at seeds 0, 1 and 2 (float32, its default config), beside the
paper's reference code as measured in the design notes.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "task_metrics.json"
BEGIN, END = "<!-- task-table: begin -->", "<!-- task-table: end -->"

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


def table() -> str:
    runs = json.loads(RESULTS.read_text())["float32"]
    lines = ["| task | metric | seed 0 | seed 1 | seed 2 | reference |", "| --- | --- | --- | --- | --- | --- |"]
    for task, (keys, reference) in ROWS.items():
        values = [runs[f"{task}/seed{s}"] for s in SEEDS]
        cells = [" / ".join(fmt(v[k]) for k in keys) for v in values]
        lines.append(f"| `{task}` | {' / '.join(f'`{k}`' for k in keys)} | {' | '.join(cells)} | {reference} |")
    return "\n".join(lines)


def readme_table(text: str) -> str:
    return text.split(BEGIN, 1)[1].split(END, 1)[0].strip()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare with README.md instead of printing")
    args = parser.parse_args(argv)
    if not args.check:
        print(table())
        return 0
    same = readme_table((ROOT / "README.md").read_text()) == table()
    print("README task table is up to date" if same else "README task table differs: run benchmarks/task_table.py")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
