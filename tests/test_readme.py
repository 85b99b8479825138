"""The README's library example runs and prints what its comments say."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def test_readme_example_prints_what_it_says():
    block = re.search(r"```python\n(.*?)```", README.read_text(), re.S).group(1)
    expected = [line.split("# ", 1)[1].split(":")[0].strip() for line in block.splitlines() if line.startswith("print(")]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(block, str(README), "exec"), {})
    printed = out.getvalue().splitlines()
    assert len(printed) == len(expected)
    for got, want in zip(printed, expected, strict=True):
        assert got.strip() == want


def test_readme_tables_are_generated_from_the_recorded_results():
    """The README's tables are what ``benchmarks/tables.py`` makes of ``benchmarks/results/``."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("tables", README.parent / "benchmarks" / "tables.py")
    tables = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tables)
    text = README.read_text()
    for name, make in tables.TABLES.items():
        assert tables.readme_table(text, name) == make(), name
