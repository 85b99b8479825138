"""TensorBoard sink: the free energy, every named term, hidden causes, action and task figures."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import torch

from ..rollout import Callback, categorical

__all__ = ["TensorBoardLogger"]


class TensorBoardLogger(Callback):
    """Writes batch means every ``every`` steps under ``log_dir``.

    Tags: ``free_energy/total``, ``energy/<unit>/<term>``, ``cause/<unit>/<index>`` (0th order of the
    hidden causes), ``categorical/<name>/<index>`` (each entry of what :func:`~pcaif.rollout.categorical` gives:
    a hybrid level's ``v``, a discrete model's posteriors), ``action/norm``, and ``metric/<name>`` from
    ``step_metrics``.
    """

    def __init__(self, log_dir: str | Path, every: int = 1, step_metrics: Callable | None = None):
        from torch.utils.tensorboard import SummaryWriter  # lazy: tensorboard is a sink

        self.writer = SummaryWriter(log_dir=str(log_dir))
        self.every = every
        self.step_metrics = step_metrics

    def on_step(self, t, out, obs, info, agent):
        if t % self.every:
            return
        scalar = self.writer.add_scalar
        scalar("free_energy/total", out.free_energy.mean().item(), t)
        for key, value in out.terms.items():
            scalar(f"energy/{key}", value.mean().item(), t)
        for name, unit in agent.units.items():
            if unit.mu_v is not None:
                for i, value in enumerate(unit.mu_v[:, 0].flatten(1).mean(0).tolist()):
                    scalar(f"cause/{name}/{i}", value, t)
        for name, probs in categorical(agent).items():
            for i, value in enumerate(probs.flatten(1).mean(0).tolist()):
                scalar(f"categorical/{name}/{i}", value, t)
        if out.action is not None:
            scalar("action/norm", out.action.norm(dim=-1).mean().item(), t)
        if self.step_metrics is not None:
            for key, value in self.step_metrics(t, out, obs, info).items():
                scalar(f"metric/{key}", torch.as_tensor(value).float().mean().item(), t)

    def log_final(self, metrics: dict) -> None:
        for key, value in metrics.items():
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                self.writer.add_scalar(f"final/{key}", value, 0)

    def on_end(self):
        self.writer.flush()

    def close(self) -> None:
        self.writer.close()
