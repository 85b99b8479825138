"""The task registry: a task is a config dataclass, a YAML of what differs from its defaults, and a small builder.

Tasks are found through the ``pcaif.tasks`` entry-point group, so any installed package can add some::

    [project.entry-points."pcaif.tasks"]
    my_task = "my_package.my_module:MyTask"

:func:`register_task` adds one at run time (a notebook, a test). The library never imports a task
package by name.
"""

from __future__ import annotations

import importlib.metadata
import importlib.resources
from pathlib import Path
from typing import Any

import torch

from .config import TaskConfig
from .core.agent import Agent, StepOutput
from .plants.base import Observation, Plant

__all__ = ["DEFAULT_TASK", "ENTRY_POINT_GROUP", "Task", "UnknownTaskError", "get_task", "list_tasks", "register_task"]

DEFAULT_TASK = "affordances"  #: the task of ``pcaif run`` without a name
ENTRY_POINT_GROUP = "pcaif.tasks"
_REGISTERED: dict[str, type[Task]] = {}


class UnknownTaskError(KeyError):
    """No task is registered under a name. Its ``str`` is the message itself (a ``KeyError``'s is its repr)."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class Task:
    """Base class of the tasks.

    Subclasses set :attr:`name`, :attr:`summary`, :attr:`config_cls` and implement :meth:`build` and
    :meth:`metrics`; :meth:`step_metrics`, :meth:`plot` and :meth:`scene` are optional. The task's
    YAML is ``configs/<name>.yaml`` inside the package that holds the task's module (:meth:`config_file`).

    The runner calls :meth:`prepare` (and, for a rollout, :meth:`build`) before it creates the run folder,
    so a task that reads files (data, checkpoints) reads them there: bad input then leaves nothing behind.
    """

    name: str = ""
    summary: str = ""
    config_cls: type[TaskConfig] = TaskConfig
    extent: float = 1.0  #: half-width of the drawing area (task units)
    trains: bool = False  #: a training job: the runner calls :meth:`train` instead of a rollout
    loops: bool = False  #: runs its own loop (e.g. one agent per body): the runner calls :meth:`run` instead of a rollout

    def __init__(self, cfg: TaskConfig):
        self.cfg = cfg

    @classmethod
    def defaults(cls) -> dict[str, Any]:
        """Values computed in Python that the YAML would otherwise spell out (a generated body), merged
        over the dataclass defaults and under the YAML."""
        return {}

    @classmethod
    def config_dir(cls):
        """The ``configs`` folder shipped with the task's package (an ``importlib.resources`` traversable), or
        ``None`` for a task defined outside a package (a script, a notebook)."""
        try:
            return importlib.resources.files(cls.__module__.partition(".")[0]) / "configs"
        except (TypeError, AttributeError, ModuleNotFoundError):  # not a package: no shipped configs
            return None

    @classmethod
    def config_file(cls):
        """The task's YAML, ``configs/<name>.yaml`` of its package, or ``None`` when it has none."""
        folder = cls.config_dir()
        path = None if folder is None else folder / f"{cls.name}.yaml"
        return path if path is not None and path.is_file() else None

    def prepare(self) -> None:
        """Read and check the task's inputs (data files, checkpoints) before anything is written; raise
        :class:`~pcaif.DataError` or :class:`~pcaif.ConfigError` on bad ones. Default: nothing to read."""

    def progress(self) -> dict[str, Any]:
        """What a :meth:`train` or :meth:`run` has done so far (e.g. ``{"steps": 120, "epochs": 3}``), for the
        ``metrics.json`` of a run that stopped early (diverged, interrupted). Rollouts are counted by the runner."""
        return {}

    def build(self) -> tuple[Agent, Plant]:
        raise NotImplementedError

    def train(self, out_dir: Path, progress: bool | None = None) -> dict[str, Any]:
        """Training tasks (``trains = True``): run, write under ``out_dir`` (``tb/``, checkpoints), return metrics."""
        raise NotImplementedError

    def run(self, out_dir: Path, progress: bool | None = None) -> tuple[dict[str, Any], list[Path]]:
        """Tasks with their own loop (``loops = True``): run, write under ``out_dir``, return the metrics and the files written."""
        raise NotImplementedError

    def callbacks(self) -> list:
        """Extra rollout callbacks whose ``data`` the runner adds to the recorder's (e.g. a GradientRecorder)."""
        return []

    def step_metrics(self, t: int, out: StepOutput, obs: Observation, info: Observation) -> dict[str, torch.Tensor]:
        """Per-step figures for TensorBoard, each ``(B,)`` or scalar."""
        return {}

    def metrics(self, data: dict[str, torch.Tensor]) -> dict[str, Any]:
        """Final figures (JSON-serialisable, task units) from the :class:`~pcaif.Recorder` data."""
        raise NotImplementedError

    def plot(self, data: dict[str, torch.Tensor], out_dir: Path) -> list[Path]:
        return []

    def scene(self, data: dict[str, torch.Tensor], t: int) -> dict[str, Any]:
        """What to draw at step ``t`` of batch element 0: ``{"arms": [...], "objects": [...]}``."""
        return {}


def register_task(cls: type[Task]) -> type[Task]:
    """Add a task at run time under ``cls.name`` (class decorator); installed packages use the entry points."""
    if not cls.name or cls.name in _REGISTERED or cls.name in _entry_points():
        raise ValueError(f"task name {cls.name!r} is empty or already registered")
    _REGISTERED[cls.name] = cls
    return cls


def _entry_points() -> dict[str, importlib.metadata.EntryPoint]:
    return {ep.name: ep for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}


def get_task(name: str) -> type[Task]:
    """The task class registered as ``name``.

    Raises:
        UnknownTaskError: (a ``KeyError``) no such task; the message lists the tasks.
    """
    if name in _REGISTERED:
        return _REGISTERED[name]
    points = _entry_points()
    if name not in points:
        names = sorted({*points, *_REGISTERED})
        raise UnknownTaskError(f"unknown task '{name}'; tasks: {', '.join(names)}")
    cls = points[name].load()
    if not (isinstance(cls, type) and issubclass(cls, Task)) or cls.name != name:
        raise TypeError(f"entry point '{name}' ({points[name].value}) is not a Task named '{name}'")
    return cls


def list_tasks() -> dict[str, str]:
    """``{name: summary}`` of every task, sorted by name."""
    names = sorted({*_entry_points(), *_REGISTERED})
    return {name: get_task(name).summary for name in names}
