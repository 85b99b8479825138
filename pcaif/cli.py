"""``pcaif`` command line.

pcaif list
pcaif run [TASK] [--steps N] [--seed S] [--out DIR] [--set key=value]… [--gif] [--no-progress]
pcaif train [CONFIG] [--out DIR] [--set key=value]… [--no-progress]
pcaif tune TASK --param key=spec… [--space FILE] --metric NAME [--direction D] [--trials N] [--set key=value]… (see pcaif.tune)

A mistake in what the user gave (a config key or value, a file that is missing or unreadable, an unknown
task, a run that diverges) is one line on stderr, ``pcaif: error: …`` naming the file, key or row, and exit
status 2; Ctrl-C is ``pcaif: interrupted`` and 130. ``--debug`` (before or after the command) shows the
traceback instead. Anything else is a bug of pcaif and shows its traceback.

A loop that runs longer than a couple of seconds (a rollout, training epochs, a planner's iterations) shows a
bar on stderr, a phase without steps (compiling the update) a status line (:mod:`pcaif.progress`);
``--no-progress`` shows neither.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import sys

from .config import ConfigError, parse_overrides
from .core.errors import DivergenceError
from .runner import run_task, task_of_config
from .tasks import DEFAULT_TASK, UnknownTaskError, get_task, list_tasks
from .tune import OptunaMissingError
from .tune import add_arguments as add_tune_arguments
from .tune import command as tune_command

TRAIN_DEFAULT = "learn_kinematics"  #: the training job of ``pcaif train`` when the config names none
#: what a user's input can cause (ConfigError and DataError are ValueErrors; OSError: a file or folder that cannot be read or made)
USER_ERRORS = (ValueError, UnknownTaskError, DivergenceError, OSError, OptunaMissingError)
EXIT_USER_ERROR = 2
EXIT_INTERRUPTED = 130  #: 128 + SIGINT, as shells report Ctrl-C
#: loggers whose INFO lines the command prints (the others, e.g. matplotlib's, only warnings)
INFO_LOGGERS = ("pcaif", "models", "train")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pcaif", description="Hierarchical active inference and predictive coding.")
    sub = parser.add_subparsers(dest="command", required=True)
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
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
        command.add_argument("--no-progress", action="store_true", help="show no progress bars or status lines")
    add_tune_arguments(sub.add_parser("tune", help="search a task's settings with Optuna (the tune extra)"))
    for command in sub.choices.values():  # also after the command; SUPPRESS keeps one given before it
        command.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show the traceback of an error")
    return parser


def _run(args) -> dict:
    overrides = parse_overrides(args.overrides)
    if args.command == "tune":
        return tune_command(args, overrides)
    progress = False if args.no_progress else None
    if args.command == "train":
        task = task_of_config(args.config, TRAIN_DEFAULT) if args.config else TRAIN_DEFAULT
        if not get_task(task).trains:
            jobs = ", ".join(name for name in list_tasks() if get_task(name).trains)
            raise ConfigError(
                f"{args.config}: a config of task '{task}', which is not a training job (training jobs: {jobs}); "
                f"run it with 'pcaif run {task}', or give the file a 'task: {TRAIN_DEFAULT}' key"
            )
        return run_task(task, overrides=overrides, out=args.out, progress=progress, config=args.config)
    for key in ("steps", "seed"):
        if getattr(args, key) is not None:
            overrides[key] = getattr(args, key)
    return run_task(args.task, overrides=overrides, out=args.out, gif=args.gif, progress=progress)


def _log_above_bars():
    """Log lines written above the progress bars (through ``tqdm.write``), not through them: the console handler
    of the root logger (``basicConfig``'s) is swapped for tqdm's while the command runs; nothing without one."""
    console = [h for h in logging.root.handlers if type(h) is logging.StreamHandler and h.stream in (sys.stdout, sys.stderr)]
    if not console:
        return contextlib.nullcontext()
    from tqdm.contrib.logging import logging_redirect_tqdm

    return logging_redirect_tqdm()


def error_line(err: BaseException) -> str:
    """``err`` as the one line after ``pcaif: error:`` (an OSError as ``FILE: what``, e.g. ``x.pt: No such file or directory``)."""
    if isinstance(err, OSError) and err.filename is not None and err.strerror:
        return f"{err.filename}: {err.strerror}"
    return "; ".join(line.strip() for line in str(err).splitlines() if line.strip()) or type(err).__name__


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    for name in INFO_LOGGERS:
        logging.getLogger(name).setLevel(logging.INFO)
    try:
        if args.command == "list":
            for name, summary in list_tasks().items():
                print(f"{name:18s} {summary}")
            return 0
        with _log_above_bars():
            metrics = _run(args)
    except KeyboardInterrupt:
        if args.debug:
            raise
        print("pcaif: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except USER_ERRORS as err:
        if args.debug:
            raise
        print(f"pcaif: error: {error_line(err)}", file=sys.stderr)
        return EXIT_USER_ERROR
    print(json.dumps(metrics, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
