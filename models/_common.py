"""Pieces shared by the arm tasks: settings, the proprioceptive pathway, the reflex arc, plots."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import torch

from pcaif import Likelihood, LinearActionMap, Precision, Sensor, Task
from pcaif.config import ConfigError, TaskConfig


@dataclasses.dataclass
class ArmTaskConfig(TaskConfig):
    """Settings of every arm task.

    Attributes:
        pi_proprio: precision of the joint-angle observation (radians⁻²).
        pi_proprio_vel: precision of the joint-velocity observation; it damps the reflex arc.
        dt_action: step of the action update (``eq:motor``).
        noise_proprio: std of the angle noise (degrees).
    """

    pi_proprio: float = 1.0
    pi_proprio_vel: float = 0.5
    dt_action: float = 2.0
    noise_proprio: float = 0.0

    def validate(self) -> None:
        super().validate()
        self.require_positive("pi_proprio", "pi_proprio_vel", "dt_action")

        if self.noise_proprio < 0:
            raise ConfigError(f"noise_proprio must be >= 0, got {self.noise_proprio}")


class ArmTask(Task):
    """A task whose config has the arm's ``lengths``: the drawing area covers the arm's reach."""

    @property
    def extent(self) -> float:
        return 1.05 * sum(self.cfg.lengths)


def select_self(x: torch.Tensor, v=None) -> torch.Tensor:
    """``g_p``: the joint angles of the self (entity 0 of a ``(B, N, J)`` state, or a ``(B, J)`` state)."""
    return x[:, 0] if x.dim() == 3 else x


def proprio_pathway(cfg: ArmTaskConfig, unit: str, joints: int):
    """Likelihood, sensor and reflex arc for joint angles and velocities observed as two orders."""
    precision = Precision(
        torch.tensor([cfg.pi_proprio, cfg.pi_proprio_vel]).view(2, 1).expand(2, joints).clone(), name=f"{unit}/proprio"
    )
    likelihood = Likelihood(select_self, precision, linear=True)
    sensor = Sensor(["joint_angles", "joint_velocities"], unit, "proprio", dt=cfg.dt)
    # velocity control: o_{t+1} = o_t + dt a and o' = a
    action_map = LinearActionMap(unit, "proprio", joints, jacobian=[cfg.dt, 1.0])
    return likelihood, sensor, action_map


def proprio_noise(cfg: ArmTaskConfig) -> dict[str, float]:
    return {"joint_angles": math.radians(cfg.noise_proprio)} if cfg.noise_proprio > 0 else {}


def first_step_within(error: torch.Tensor, tol: float) -> torch.Tensor:
    """``(T, B)`` errors → ``(B,)`` first step from which the error stays below ``tol`` (−1 if never)."""
    ok = error < tol
    stays = torch.flip(torch.cummin(torch.flip(ok.int(), [0]), dim=0).values, [0]).bool()
    first = torch.argmax(stays.int(), dim=0)
    return torch.where(stays.any(0), first, torch.full_like(first, -1))


def save_figure(fig, out_dir: Path, name: str) -> Path:
    import matplotlib.pyplot as plt

    path = out_dir / name
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def subplots(rows: int, figsize=(7, 7)):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(rows, 1, figsize=figsize, sharex=True)
