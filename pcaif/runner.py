"""Run a registered task and write its outputs: the run contract (the README's Commands section)."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import shutil
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
import yaml

from .config import ConfigError, build_config, config_layers, load_yaml, to_dict
from .core.errors import DivergenceError
from .logging import TensorBoardLogger, save_gif
from .progress import showing
from .rollout import Callback, Recorder, rollout
from .tasks import DEFAULT_TASK, UnknownTaskError, get_task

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
    name = f"task '{task}'"
    sources = [name, *[str(source)] * len(layers), name]  # a file's keys and values are named by the file
    return build_config(cls.config_cls, cls.defaults(), *layers, dict(overrides or {}), source=name, sources=sources)


def task_of_config(path: str | Path, default: str) -> str:
    """The task a config file is for: its ``task`` key, else the task its file name names
    (``configs/reach.yaml`` is ``reach``'s), else ``default``."""
    path = Path(path)
    task = load_yaml(path).get("task")
    if task is None:
        with contextlib.suppress(UnknownTaskError):
            return get_task(path.stem).name
        return default
    if not isinstance(task, str):
        raise ConfigError(f"{path}: 'task' must be a task name, got {task!r}")
    return task


STATUS_COMPLETED = "completed"  #: ``metrics.json``'s ``status`` of a run that ran to its end
STATUS_DIVERGED = "diverged"  #: … of one stopped by a :class:`~pcaif.DivergenceError`
STATUS_INTERRUPTED = "interrupted"  #: … of one stopped by Ctrl-C (``KeyboardInterrupt``)
STATUS_FAILED = "failed"  #: … of one stopped by any other error after its first step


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

    The config is resolved and the task's inputs are read and its agent built before the output folder is
    made, so bad input leaves no folder behind; a run that fails before its first step removes the folder
    it made. A run stopped after that by a divergence, Ctrl-C or another error still writes ``metrics.json``
    with its ``status`` (``diverged``, ``interrupted``, ``failed``), the ``error`` and the ``steps`` done, and
    closes its TensorBoard writer, then re-raises.

    Args:
        out: the output folder (default ``runs/<task>-<time>``); an existing folder is written into.
        config: a YAML file to use instead of ``configs/<task>.yaml``.
        progress: bars and status lines of building and running the task (:mod:`pcaif.progress`): ``None``
            shows them once a loop or phase has run a couple of seconds, ``True`` at once, ``False`` never.

    Returns:
        the metrics written to ``metrics.json`` (``status`` ``completed``).

    Raises:
        ConfigError: a bad config, or ``out`` (or a folder above it) is an existing file.
        DataError: an input file of the task is missing or unreadable.
    """
    name = task or DEFAULT_TASK
    cfg = resolve_config(name, overrides, config)
    out_dir = _output_folder(name, out)
    started = time.perf_counter()
    with default_dtype(cfg.dtype), showing(progress):
        job = get_task(name)(cfg)
        job.prepare()
        run = _RolloutRun(job) if not (job.trains or job.loops) else None  # builds the agent: nothing written yet
        created = not out_dir.exists()
        out_dir.mkdir(parents=True, exist_ok=True)
        try:
            (out_dir / "config.yaml").write_text(yaml.safe_dump({"task": name, **to_dict(cfg)}, sort_keys=False))
            metrics, files = _execute(job, run, out_dir, gif, progress)
        except BaseException as err:
            _stopped(job, run, out_dir, created, err, time.perf_counter() - started)
            raise
    metrics = {"task": name, "seed": cfg.seed, "batch_size": cfg.batch_size, "status": STATUS_COMPLETED, **metrics}
    metrics["wall_s"] = time.perf_counter() - started
    metrics["files"] = files
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    log.info("%s: wrote %s", name, out_dir)
    return metrics


def _output_folder(name: str, out: str | Path | None) -> Path:
    """``out``, or a new ``runs/<name>-<time>[-<n>]``; a ConfigError if it, or a folder above it, is a file."""
    if out is None:
        base = Path("runs") / f"{name}-{time.strftime('%Y%m%d-%H%M%S')}"
        path, n = base, 1
        while path.exists():  # two runs started in the same second do not share a folder
            path, n = base.with_name(f"{base.name}-{n}"), n + 1
        return path
    path = Path(out)
    for folder in (path, *path.parents):
        if folder.exists():
            if not folder.is_dir():
                what = "exists and is not a folder" if folder == path else f"cannot be made: {folder} is a file"
                raise ConfigError(f"--out {path}: {what}")
            break
    return path


def _execute(job, run: _RolloutRun | None, out_dir: Path, gif: bool, progress: bool | None) -> tuple[dict[str, Any], list[str]]:
    """Run a prepared job into ``out_dir``: its metrics and the names of the files it wrote."""
    if run is not None:
        return run(out_dir, gif, progress)
    if job.trains:
        return job.train(out_dir, progress), []
    metrics, paths = job.run(out_dir, progress)
    return metrics, [Path(p).name for p in paths]


def _stopped(job, run: _RolloutRun | None, out_dir: Path, created: bool, err: BaseException, wall: float) -> None:
    """After a run raised ``err``: remove the folder it made if it took no step, else write its ``metrics.json``."""
    done = {"steps": run.steps} if run is not None else job.progress()
    if not done.get("steps") and not isinstance(err, (DivergenceError, KeyboardInterrupt)):
        if created:
            shutil.rmtree(out_dir, ignore_errors=True)
        return
    status = {DivergenceError: STATUS_DIVERGED, KeyboardInterrupt: STATUS_INTERRUPTED}
    status = next((s for cls, s in status.items() if isinstance(err, cls)), STATUS_FAILED)
    cfg = job.cfg
    metrics = {"task": job.name, "seed": cfg.seed, "batch_size": cfg.batch_size, "status": status, "steps": 0, **done}
    metrics.update(error=f"{type(err).__name__}: {err}" if str(err) else type(err).__name__, wall_s=wall, files=[])
    (out_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    log.info("%s: %s after %d steps; wrote %s", job.name, status, metrics["steps"], out_dir / "metrics.json")


def build_job(job) -> tuple[Any, Any]:
    """``job.build()``, then the config's ``integrator.substeps`` and ``integrator.method`` set on the agent.

    Raises:
        ConfigError: ``integrator.substeps`` other than 1, or a ``method`` other than ``euler``, for a task whose
            agent does not integrate in time.
    """
    agent, plant = job.build()
    settings = job.cfg.integrator
    if hasattr(agent, "substeps"):
        if settings.substeps:
            agent.substeps = settings.substeps
        else:  # 0: the build chose them (the IE arm's, from the curvature): the run's config records the number taken
            settings = job.cfg.integrator = dataclasses.replace(settings, substeps=agent.substeps)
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
    and on the plant's device, without TensorBoard, plots, progress bars or status lines.

    Returns:
        ``(job, data)``: the task object (for its :meth:`~pcaif.Task.metrics`) and the recorded data.
    """
    cfg = resolve_config(task, overrides)
    job = get_task(task)(cfg)
    with showing(False):  # nor a planner's status while the agent is built
        agent, plant = build_job(job)
        recorder = Recorder()
        rollout(agent, plant, cfg.steps, seed=cfg.seed, callbacks=[recorder], progress=False)
    return job, recorder.data


class _StepCounter(Callback):
    """Counts the steps a rollout has taken, for the ``metrics.json`` of a run that stops early."""

    def __init__(self):
        self.steps = 0

    def on_step(self, t, out, obs, info, agent):
        self.steps = t + 1


class _RolloutRun:
    """A rollout job, built (agent and plant, moved and compiled) on construction; called to run it into a folder."""

    def __init__(self, job):
        cfg = self.cfg = job.cfg
        self.job = job
        self.agent, self.plant = build_job(job)
        self.agent.to(cfg.device)
        if cfg.compile:
            self.agent.compile_update()
        self.counter = _StepCounter()

    @property
    def steps(self) -> int:
        return self.counter.steps

    def __call__(self, out_dir: Path, gif: bool, progress: bool | None) -> tuple[dict[str, Any], list[str]]:
        """Roll out with a recorder and TensorBoard, then plot; returns the metrics and the files written."""
        job, cfg = self.job, self.cfg
        recorder = Recorder()
        board = TensorBoardLogger(out_dir / "tb", every=cfg.log_every, step_metrics=job.step_metrics)
        extra = job.callbacks()
        try:
            callbacks = [self.counter, recorder, board, *extra]
            result = rollout(self.agent, self.plant, cfg.steps, seed=cfg.seed, callbacks=callbacks, progress=progress)
            for callback in extra:
                recorder.data.update(callback.data)
            metrics: dict[str, Any] = {
                "steps": cfg.steps,
                "ms_per_step": result.ms_per_step,
                "free_energy_final": float(result.last.free_energy.mean()),
                **job.metrics(recorder.data),
            }
            board.log_final(metrics)
        finally:
            board.close()  # flushed and closed also when the rollout stops early
        files = [str(p.name) for p in job.plot(recorder.data, out_dir)]
        if gif:
            stride = max(1, cfg.steps // GIF_FRAMES)
            frames = [job.scene(recorder.data, t) for t in range(0, cfg.steps, stride)]
            save_gif(frames, out_dir / f"{job.name}.gif", extent=job.extent)
            files.append(f"{job.name}.gif")
        return metrics, files
