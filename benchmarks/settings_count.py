"""How many settings each task names: its YAML (presets expanded) and its ``Task.defaults()``, before and now.

    python benchmarks/settings_count.py [--tasks a,b] [--before 2bd5b57] [--now HEAD]

A setting is a leaf key of the merged layers, dotted (``planner.pi``); a list is one value (``targets``,
``body.links``), and a key set by a preset and again by the YAML counts once. The YAMLs are read from
git (``git show REV:configs/<task>.yaml``, and ``configs/presets/<name>.yaml`` at the same revision) through
:func:`pcaif.config.config_layers`, so presets expand as the runner expands them; ``task:`` is not a
setting. ``defaults()`` is the installed task class's (the working tree's code), counted for ``--now``
only: at ``2bd5b57`` (before the architecture refactor) there were no presets and no ``defaults()``, and
the YAMLs were flat.

A task's own config class counts too, at both revisions: every field it gives a default of its own that is
a field of a library config class (:data:`LIBRARY_CONFIGS`), read from the task's module at the revision
(``models/<task>.py`` or ``models/<task>/config.py``) by its syntax tree. At ``2bd5b57`` most tasks set their
tuning there (``length_unit``, ``substeps``, ``pi_extrinsic``), and the YAML held only a few keys. A field
of its own that no library class has (``pi_hold``) is a component's default and is not counted, nor is
what a library dataclass's defaults hold. A class field counts as one key (``posture``), even where it
replaces several leaves. Results go to ``benchmarks/results/settings_count.json``.
"""

from __future__ import annotations

import argparse
import ast
import subprocess
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from _results import write_results

from pcaif.config import config_layers, nest
from pcaif.tasks import get_task, list_tasks

ROOT = Path(__file__).resolve().parent.parent
BEFORE = "2bd5b57"  #: the last commit before the architecture refactor
NOW = "HEAD"
#: the config classes a task's own one derives from, and the files that define them (at either revision)
LIBRARY_CONFIGS = ("TaskConfig", "ArmTaskConfig", "IEArmConfig")
LIBRARY_SOURCES = ("pcaif/config.py", "models/_common.py", "models/_ie.py")


class GitPath:
    """A file or folder of the repository at ``rev``, with the few methods :func:`config_layers` reads."""

    def __init__(self, rev: str, path: str):
        self.rev, self.path = rev, path.rstrip("/")
        self.name = self.path.rsplit("/", 1)[-1]

    def __truediv__(self, name: str) -> GitPath:
        return GitPath(self.rev, f"{self.path}/{name}")

    def __str__(self) -> str:
        return f"{self.rev}:{self.path}"

    def _git(self, *args: str) -> subprocess.CompletedProcess:
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True)

    def is_file(self) -> bool:
        return self._git("cat-file", "-e", f"{self.rev}:{self.path}").returncode == 0 and not self.is_dir()

    def is_dir(self) -> bool:
        return self._git("cat-file", "-t", f"{self.rev}:{self.path}").stdout.strip() == "tree"

    def read_text(self) -> str:
        return self._git("show", f"{self.rev}:{self.path}").stdout

    def iterdir(self) -> list[GitPath]:
        names = self._git("ls-tree", "--name-only", f"{self.rev}:{self.path}").stdout.split()
        return [self / n for n in names]


def short_hash(rev: str) -> str:
    """``rev`` as a short commit hash (so that ``HEAD`` in the results names the commit it was)."""
    return subprocess.run(
        ["git", "rev-parse", "--short", rev], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.strip()


def merge(into: dict[str, Any], layer: Mapping[str, Any]) -> dict[str, Any]:
    """``layer`` merged over ``into`` (nested mappings merged key by key, anything else replaced)."""
    for key, value in layer.items():
        if isinstance(value, Mapping) and isinstance(into.get(key), dict):
            merge(into[key], value)
        else:
            into[key] = dict(value) if isinstance(value, Mapping) else value
    return into


def leaf_keys(tree: Mapping[str, Any], prefix: str = "") -> list[str]:
    """The dotted keys of ``tree``'s leaves (a list is a leaf)."""
    keys = []
    for key, value in tree.items():
        if isinstance(value, Mapping) and value:
            keys += leaf_keys(value, f"{prefix}{key}.")
        else:
            keys.append(f"{prefix}{key}")
    return keys


def yaml_keys(task: str, rev: str) -> dict[str, list[str]] | None:
    """``{"presets": keys, "yaml": keys}`` of ``configs/<task>.yaml`` at ``rev``, or ``None`` where it has none."""
    path = GitPath(rev, f"configs/{task}.yaml")
    if not path.is_file():
        return None
    *presets, own = [nest(layer) for layer in config_layers(path, GitPath(rev, "configs/presets"))]
    own.pop("task", None)
    merged_presets = {}
    for layer in presets:
        merge(merged_presets, layer)
    return {"presets": leaf_keys(merged_presets), "yaml": leaf_keys(own)}


def _config_classes(source: str) -> list[ast.ClassDef]:
    """The classes of ``source`` whose name ends in ``Config``."""
    return [n for n in ast.walk(ast.parse(source)) if isinstance(n, ast.ClassDef) and n.name.endswith("Config")]


def _field_names(cls: ast.ClassDef) -> list[str]:
    """The dataclass fields ``cls`` declares with a default (``name: type = value``)."""
    return [n.target.id for n in cls.body if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name) and n.value]


def class_keys(task: str, rev: str) -> list[str]:
    """The fields ``task``'s own config classes at ``rev`` give defaults of their own, among the library config
    classes' fields (:data:`LIBRARY_CONFIGS`)."""
    library = set()
    for path in LIBRARY_SOURCES:
        source = GitPath(rev, path)
        if source.is_file():
            for cls in _config_classes(source.read_text()):
                library |= set(_field_names(cls)) if cls.name in LIBRARY_CONFIGS else set()
    keys = set()
    for path in (f"models/{task}.py", f"models/{task}/config.py"):
        source = GitPath(rev, path)
        if source.is_file():
            for cls in _config_classes(source.read_text()):
                keys |= set(_field_names(cls)) & library if cls.name not in LIBRARY_CONFIGS else set()
    return sorted(keys)


def count(task: str, before: str, now: str) -> dict:
    """One task's row: the settings it names at ``before`` (its YAML) and at ``now`` (defaults ← presets ← YAML)."""
    old, new = yaml_keys(task, before), yaml_keys(task, now)
    defaults = leaf_keys(nest(get_task(task).defaults()))
    classes_before, classes_now = class_keys(task, before), class_keys(task, now)
    keys_now = sorted({*defaults, *classes_now, *(new["presets"] + new["yaml"] if new else [])})
    keys_before = None if old is None else sorted({*old["presets"], *old["yaml"], *classes_before})
    return {
        "task": task,
        "before": None if keys_before is None else len(keys_before),
        "before_from_class": len(classes_before),
        "now": len(keys_now),
        "now_from_presets": 0 if new is None else len(new["presets"]),
        "now_from_yaml": 0 if new is None else len(new["yaml"]),
        "now_from_defaults": len(defaults),
        "now_from_class": len(classes_now),
        "keys_before": keys_before,
        "keys_now": keys_now,
    }


def table(rows: list[dict]) -> str:
    lines = ["| task | before | now (presets / yaml / defaults() / class) | keys now |", "| --- | --- | --- | --- |"]
    for r in rows:
        before = "—" if r["before"] is None else r["before"]
        parts = f"{r['now_from_presets']} / {r['now_from_yaml']} / {r['now_from_defaults']} / {r['now_from_class']}"
        lines.append(f"| `{r['task']}` | {before} | {r['now']} ({parts}) | {', '.join(r['keys_now'])} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", help="comma-separated task names (default: every registered task)")
    parser.add_argument("--before", default=BEFORE, help="the earlier git revision")
    parser.add_argument("--now", default=NOW, help="the later git revision")
    args = parser.parse_args(argv)
    tasks = args.tasks.split(",") if args.tasks else list(list_tasks())
    before, now = (short_hash(rev) for rev in (args.before, args.now))
    rows = [count(task, before, now) | {"revisions": [before, now]} for task in tasks]
    print(table(rows))
    total = [sum(r[k] or 0 for r in rows if r["before"] is not None) for k in ("before", "now")]
    print(f"tasks present at both revisions: {total[0]} settings before, {total[1]} now")
    write_results("settings_count", rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
