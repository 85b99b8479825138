"""The task registry: a task is a config dataclass plus a small builder, chosen by name."""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

import torch

from .config import TaskConfig
from .core.agent import Agent, StepOutput
from .plants.base import Observation, Plant

__all__ = ["Task", "register_task", "get_task", "list_tasks", "DEFAULT_TASK"]

DEFAULT_TASK = "affordances"
_REGISTRY: dict[str, type[Task]] = {}


class Task:
    """Base class of the tasks in ``models/``.

    Subclasses set :attr:`name`, :attr:`summary`, :attr:`config_cls` and implement :meth:`build` and
    :meth:`metrics`; :meth:`step_metrics`, :meth:`plot` and :meth:`scene` are optional.
    """

    name: str = ""
    summary: str = ""
    config_cls: type[TaskConfig] = TaskConfig
    extent: float = 1.0  #: half-width of the drawing area (task units)
    trains: bool = False  #: a training job: the runner calls :meth:`train` instead of a rollout

    def __init__(self, cfg: TaskConfig):
        self.cfg = cfg

    def build(self) -> tuple[Agent, Plant]:
        raise NotImplementedError

    def train(self, out_dir: Path, progress: bool | None = None) -> dict[str, Any]:
        """Training tasks (``trains = True``): run, write under ``out_dir`` (``tb/``, checkpoints), return metrics."""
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
    """Class decorator adding a task to the registry under ``cls.name``."""
    if not cls.name or cls.name in _REGISTRY:
        raise ValueError(f"task name {cls.name!r} is empty or already registered")
    _REGISTRY[cls.name] = cls
    return cls


def _load_models() -> None:
    importlib.import_module("models")


def get_task(name: str) -> type[Task]:
    _load_models()
    if name not in _REGISTRY:
        raise KeyError(f"unknown task {name!r}; tasks: {', '.join(sorted(_REGISTRY))}")
    return _REGISTRY[name]


def list_tasks() -> dict[str, str]:
    _load_models()
    return {name: cls.summary for name, cls in sorted(_REGISTRY.items())}
