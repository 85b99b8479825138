"""``pcaif`` command line.

pcaif list
pcaif run [TASK] [--steps N] [--seed S] [--out DIR] [--set key=value]… [--gif] [--no-progress]
pcaif train [CONFIG] [--out DIR] [--set key=value]… [--no-progress]
pcaif tune TASK --param key=spec… [--space FILE] --metric NAME [--direction D] [--trials N] [--set key=value]… (see pcaif.tune)
"""

from __future__ import annotations

import argparse
import json
import logging
import sys

from .config import ConfigError, parse_overrides
from .core.errors import DivergenceError
from .runner import run_task, task_of_config
from .tasks import DEFAULT_TASK, list_tasks
from .tune import add_arguments as add_tune_arguments
from .tune import command as tune_command

TRAIN_DEFAULT = "learn_kinematics"  #: the training job of ``pcaif train`` when the config names none


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pcaif", description="Hierarchical active inference and predictive coding.")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list the tasks")
    run = sub.add_parser("run", help="run a task")
    run.add_argument("task", nargs="?", default=None, help=f"task name (default: {DEFAULT_TASK})")
    run.add_argument("--steps", type=int, help="number of steps")
    run.add_argument("--seed", type=int, help="seed of the plant")
    run.add_argument("--gif", action="store_true", help="also write a GIF of the run")
    train = sub.add_parser("train", help="run a training job from a config file")
    train.add_argument("config", nargs="?", help=f"YAML file; its 'task' key names the job (default: {TRAIN_DEFAULT})")
    for command in (run, train):
        command.add_argument("--out", help="output folder (default: runs/<task>-<time>)")
        command.add_argument(
            "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help="override a config key"
        )
        command.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    add_tune_arguments(sub.add_parser("tune", help="search a task's settings with Optuna (the tune extra)"))
    return parser


def _run(args) -> dict:
    overrides = parse_overrides(args.overrides)
    if args.command == "tune":
        return tune_command(args, overrides)
    progress = False if args.no_progress else None
    if args.command == "train":
        task = task_of_config(args.config, TRAIN_DEFAULT) if args.config else TRAIN_DEFAULT
        return run_task(task, overrides=overrides, out=args.out, progress=progress, config=args.config)
    for key in ("steps", "seed"):
        if getattr(args, key) is not None:
            overrides[key] = getattr(args, key)
    return run_task(args.task, overrides=overrides, out=args.out, gif=args.gif, progress=progress)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if args.command == "list":
        for name, summary in list_tasks().items():
            print(f"{name:18s} {summary}")
        return 0
    try:
        metrics = _run(args)
    except (ConfigError, KeyError, DivergenceError, ValueError) as err:
        print(f"pcaif: error: {err}", file=sys.stderr)
        return 2
    print(json.dumps(metrics, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
