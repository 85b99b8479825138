"""Where the benchmarks write what they measured: ``benchmarks/results/<name>.json`` with the command, the
machine and the date beside the rows, so that a figure in the docs can be traced to the run that made it."""

from __future__ import annotations

import json
import os
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path

import torch

RESULTS = Path(__file__).resolve().parent / "results"
CODE = ("pcaif", "models", "configs", "train")  #: what a measurement depends on (for :func:`revision`)


def revision() -> str | None:
    """The commit of the checkout whose ``pcaif`` this process imported (which need not be this script's: an
    editable install points at one checkout), ``+dirty`` when its library, tasks or configs differ from that
    commit; ``None`` outside git."""
    import pcaif

    git = ["git", "-C", str(Path(pcaif.__file__).resolve().parent.parent)]
    head = subprocess.run([*git, "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    if head.returncode != 0:
        return None
    changed = subprocess.run([*git, "status", "--porcelain", "--", *CODE], capture_output=True, text=True).stdout.strip()
    return head.stdout.strip() + ("+dirty" if changed else "")


def write_results(name: str, rows: list[dict], **extra) -> Path:
    """Write ``rows`` to ``results/<name>.json`` with the command line, machine, torch version, date and the
    revision of the code measured (and ``extra`` fields, e.g. the machine's load, before the rows)."""
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"{name}.json"
    record = {
        "command": shlex.join(["python", os.path.relpath(os.path.abspath(sys.argv[0]), RESULTS.parent.parent), *sys.argv[1:]]),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.system()}",
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "date": time.strftime("%Y-%m-%d"),
        "revision": revision(),
        **extra,
        "rows": rows,
    }
    path.write_text(json.dumps(record, indent=1))
    print(f"wrote {path}")
    return path
