"""``pcaif`` command line: ``pcaif list``, ``pcaif run [TASK] [--steps N] [--seed S] [--out DIR] [--set k=v]…``."""

from __future__ import annotations

import argparse
import json
import logging
import sys

from .config import ConfigError, parse_overrides
from .core.errors import DivergenceError
from .runner import run_task
from .tasks import DEFAULT_TASK, list_tasks


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pcaif", description="Hierarchical active inference and predictive coding.")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="list the tasks")
    run = sub.add_parser("run", help="run a task")
    run.add_argument("task", nargs="?", default=None, help=f"task name (default: {DEFAULT_TASK})")
    run.add_argument("--steps", type=int, help="number of steps")
    run.add_argument("--seed", type=int, help="seed of the plant")
    run.add_argument("--out", help="output folder (default: runs/<task>-<time>)")
    run.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE", help="override a config key")
    run.add_argument("--gif", action="store_true", help="also write a GIF of the run")
    run.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if args.command == "list":
        for name, summary in list_tasks().items():
            print(f"{name:14s} {summary}")
        return 0
    try:
        overrides = parse_overrides(args.overrides)
        for key in ("steps", "seed"):
            if getattr(args, key) is not None:
                overrides[key] = getattr(args, key)
        metrics = run_task(
            args.task, overrides=overrides, out=args.out, gif=args.gif, progress=False if args.no_progress else None
        )
    except (ConfigError, KeyError, DivergenceError, ValueError) as err:
        print(f"pcaif: error: {err}", file=sys.stderr)
        return 2
    print(json.dumps(metrics, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
