"""Where the benchmarks write what they measured: ``benchmarks/results/<name>.json`` with the command, the
machine and the date beside the rows, so that a figure in the docs can be traced to the run that made it."""

from __future__ import annotations

import json
import os
import platform
import shlex
import sys
import time
from pathlib import Path

import torch

RESULTS = Path(__file__).resolve().parent / "results"


def write_results(name: str, rows: list[dict], **extra) -> Path:
    """Write ``rows`` to ``results/<name>.json`` with the command line, machine, torch version and date (and
    ``extra`` fields, e.g. the machine's load, before the rows)."""
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"{name}.json"
    record = {
        "command": shlex.join(["python", os.path.relpath(os.path.abspath(sys.argv[0]), RESULTS.parent.parent), *sys.argv[1:]]),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.system()}",
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "date": time.strftime("%Y-%m-%d"),
        **extra,
        "rows": rows,
    }
    path.write_text(json.dumps(record, indent=1))
    print(f"wrote {path}")
    return path
