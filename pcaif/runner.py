"""Run a registered task and write its outputs (the run contract of DESIGN.md §4)."""

from __future__ import annotations

import contextlib
import json
import logging
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
import yaml

from .config import ConfigError, build_config, config_layers, load_yaml, to_dict
from .logging import TensorBoardLogger, save_gif
from .rollout import Recorder, rollout
from .tasks import DEFAULT_TASK, get_task

__all__ = ["run_task", "resolve_config", "record_task", "build_job"]

log = logging.getLogger(__name__)
GIF_FRAMES = 120  #: at most this many frames in a GIF


@contextlib.contextmanager
def default_dtype(name: str):
    previous = torch.get_default_dtype()
    torch.set_default_dtype(getattr(torch, name))
    try:
        yield
    finally:
        torch.set_default_dtype(previous)


def resolve_config(task: str, overrides: Mapping[str, Any] | None = None, path: str | Path | None = None):
    """The task's config: dataclass defaults ← the task's :meth:`~pcaif.Task.defaults` ← its YAML (or the file
    ``path``, with the presets either names) ← ``overrides`` (nested or dotted keys)."""
    cls = get_task(task)
    source = cls.config_file() if path is None else Path(path)
    folder = cls.config_dir()
    layers = [] if source is None else config_layers(source, None if folder is None else folder / "presets")
    for layer in layers:
        layer.pop("task", None)
    return build_config(cls.config_cls, cls.defaults(), *layers, dict(overrides or {}), source=f"task '{task}'")


def task_of_config(path: str | Path, default: str) -> str:
    """The ``task`` key of a config file (``default`` when it has none)."""
    return load_yaml(Path(path)).get("task", default)


def run_task(
    task: str | None = None,
    *,
    overrides: Mapping[str, Any] | None = None,
    out: str | Path | None = None,
    gif: bool = False,
    progress: bool | None = None,
    config: str | Path | None = None,
) -> dict[str, Any]:
    """Run ``task`` (default: the flagship) and write ``config.yaml``, ``metrics.json``, ``tb/``, plots, GIF.

    Args:
        config: a YAML file to use instead of ``configs/<task>.yaml``.

    Returns:
        the metrics written to ``metrics.json``.
    """
    name = task or DEFAULT_TASK
    cfg = resolve_config(name, overrides, config)
    out_dir = Path(out) if out else Path("runs") / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "config.yaml").write_text(yaml.safe_dump({"task": name, **to_dict(cfg)}, sort_keys=False))
    started = time.perf_counter()
    with default_dtype(cfg.dtype):
        job = get_task(name)(cfg)
        if job.trains:
            metrics, files = job.train(out_dir, progress), []
        elif job.loops:
            metrics, paths = job.run(out_dir, progress)
            files = [Path(p).name for p in paths]
        else:
            metrics, files = _rollout_job(job, out_dir, gif, progress)
    metrics = {"task": name, "seed": cfg.seed, "batch_size": cfg.batch_size, **metrics}
    metrics["wall_s"] = time.perf_counter() - started
    metrics["files"] = files
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    log.info("%s: wrote %s", name, out_dir)
    return metrics


def build_job(job) -> tuple[Any, Any]:
    """``job.build()``, then the config's ``integrator.substeps`` and ``integrator.method`` set on the agent.

    Raises:
        ConfigError: ``integrator.substeps`` other than 1, or a ``method`` other than ``euler``, for a task whose
            agent does not integrate in time.
    """
    agent, plant = job.build()
    settings = job.cfg.integrator
    if hasattr(agent, "substeps"):
        agent.substeps = settings.substeps
    elif settings.substeps != 1:
        raise ConfigError(f"integrator.substeps: the agent of task '{job.name}' takes no Euler steps (substeps must be 1)")
    if hasattr(agent, "integrator"):
        agent.integrator = settings.make_integrator()
    elif settings.method != "euler":
        raise ConfigError(f"integrator.method: the agent of task '{job.name}' takes no integrator steps (method must be 'euler')")
    return agent, plant


def record_task(task: str, overrides: Mapping[str, Any] | None = None):
    """Build ``task`` with ``overrides`` and roll it out for its ``steps`` with a Recorder, writing nothing.

    For tests and parameter searches: it runs in the current default dtype (not the config's ``dtype``)
    and on the plant's device, without TensorBoard, plots or progress bar.

    Returns:
        ``(job, data)``: the task object (for its :meth:`~pcaif.Task.metrics`) and the recorded data.
    """
    cfg = resolve_config(task, overrides)
    job = get_task(task)(cfg)
    agent, plant = build_job(job)
    recorder = Recorder()
    rollout(agent, plant, cfg.steps, seed=cfg.seed, callbacks=[recorder], progress=False)
    return job, recorder.data


def _rollout_job(job, out_dir: Path, gif: bool, progress: bool | None) -> tuple[dict[str, Any], list[str]]:
    """Build, roll out with a recorder and TensorBoard, then plot; returns the metrics and the files written."""
    cfg = job.cfg
    agent, plant = build_job(job)
    agent.to(cfg.device)
    if cfg.compile:
        agent.compile_update()
    recorder = Recorder()
    board = TensorBoardLogger(out_dir / "tb", every=cfg.log_every, step_metrics=job.step_metrics)
    extra = job.callbacks()
    result = rollout(agent, plant, cfg.steps, seed=cfg.seed, callbacks=[recorder, board, *extra], progress=progress)
    for callback in extra:
        recorder.data.update(callback.data)
    metrics: dict[str, Any] = {
        "steps": cfg.steps,
        "ms_per_step": result.ms_per_step,
        "free_energy_final": float(result.last.free_energy.mean()),
        **job.metrics(recorder.data),
    }
    board.log_final(metrics)
    board.close()
    files = [str(p.name) for p in job.plot(recorder.data, out_dir)]
    if gif:
        stride = max(1, cfg.steps // GIF_FRAMES)
        frames = [job.scene(recorder.data, t) for t in range(0, cfg.steps, stride)]
        save_gif(frames, out_dir / f"{job.name}.gif", extent=job.extent)
        files.append(f"{job.name}.gif")
    return metrics, files
