"""``random_bodies``: one IE-arm recipe on many bodies nobody tuned for (planar chains of 2–8 links, random lengths
and limits, a random reachable target each, started stretched out).

Every body is its own agent (the bodies differ in structure), built by :func:`~pcaif.bodies.build_ie_arm`
from the same settings; ``--set torque=true`` drives the joints by torques. Described in ``docs/tasks.md``.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import torch

from pcaif import Task
from pcaif.bodies import ActuatorSettings, BodySettings, IEArmSettings, PostureSettings, build_ie_arm
from pcaif.config import ConfigError, TaskConfig
from pcaif.kinematics import chain, tree_forward_kinematics
from pcaif.progress import bar
from pcaif.rollout import Callback, rollout


def _posture() -> PostureSettings:
    return PostureSettings(enabled=True)


@dataclasses.dataclass
class RandomBodiesConfig(TaskConfig):
    """Attributes:
    bodies: how many; links: ``[min, max]`` links of a chain; ratio: longest to shortest link length at most.
    torque: torque-driven joints (inertia in [0.5, 2], damping in [0.2, 1], torque limit 1) instead of velocities.
    tolerance: success is the hand within this fraction of the chain's reach of the target at the end.
    posture: the reaching intention (:class:`~pcaif.bodies.PostureSettings`); the rest of the arm's settings are the defaults.
    """

    steps: int = 300
    bodies: int = 100
    links: list[int] = dataclasses.field(default_factory=lambda: [2, 8])
    ratio: float = 3.0
    torque: bool = False
    tolerance: float = 0.05
    posture: PostureSettings = dataclasses.field(default_factory=_posture)

    def check(self) -> None:
        super().check()
        self.require_at_least(1, "bodies")
        self.require_length(2, "links")
        if not 1 <= self.links[0] <= self.links[1]:
            raise ConfigError(f"links must be [min, max] with 1 <= min <= max, got {self.links}")
        if not self.ratio >= 1:
            raise ConfigError(f"ratio must be >= 1, got {self.ratio}")
        self.require_positive("tolerance")


def random_body(cfg: RandomBodiesConfig, gen: torch.Generator) -> IEArmSettings:
    """A chain drawn from ``gen``: lengths in ``[50, 50 ratio]``, a free root and limits ``[−lo, hi]`` with lo, hi
    in [10°, 160°], a target at the hand of a random posture inside the limits, the chain stretched out at 0."""
    n = int(torch.randint(cfg.links[0], cfg.links[1] + 1, (1,), generator=gen))
    lengths = 50.0 * (1 + (cfg.ratio - 1) * torch.rand(n, generator=gen, dtype=torch.float64))
    limits = torch.stack([-(10 + 150 * torch.rand(n, generator=gen)), 10 + 150 * torch.rand(n, generator=gen)], 1).double()
    limits[0] = torch.tensor([-180.0, 180.0])
    posture = torch.deg2rad(limits[:, 0] + torch.rand(n, generator=gen, dtype=torch.float64) * (limits[:, 1] - limits[:, 0]))
    target = tree_forward_kinematics(posture, lengths, chain([1.0] * n).ancestors.double())[1][-1]
    inertia, damping = 0.5 + 1.5 * torch.rand(n, generator=gen), 0.2 + 0.8 * torch.rand(n, generator=gen)
    actuator = ActuatorSettings(kind="torque", inertia=inertia.tolist(), damping=damping.tolist()) if cfg.torque else ActuatorSettings()
    body = BodySettings(lengths=lengths.tolist(), init_deg=[0.0] * n, limits_deg=limits.tolist())
    return IEArmSettings(body=body, targets=[{"name": "target", "start": target.tolist()}], posture=cfg.posture, actuator=actuator)


def reach_body(arm: IEArmSettings, cfg: RandomBodiesConfig, seed: int) -> torch.Tensor:
    """``(T,)`` hand–target distance over the run, in units of the chain's reach."""
    built = build_ie_arm(arm, cfg.integrator, seed=seed, device=cfg.device)
    target, reach, dist = torch.tensor(arm.targets[0]["start"]), sum(arm.body.lengths), []

    class Distance(Callback):
        def on_step(self, t, out, obs, info, agent):
            dist.append(float((info["hand"][0].cpu().double() - target).norm()) / reach)

    rollout(built.agent, built.plant, cfg.steps, seed=seed, callbacks=[Distance()], progress=False)
    return torch.tensor(dist)


class RandomBodiesTask(Task):
    name = "random_bodies"
    summary = "the default IE-arm recipe on 100 random planar chains (2–8 links); --set torque=true"
    config_cls = RandomBodiesConfig
    loops = True  # one agent per body
    _rows: list[dict] | tuple = ()  #: one row a body done, filled by :meth:`run`

    def run(self, out_dir: Path, progress: bool | None = None) -> tuple[dict, list[Path]]:
        cfg, gen = self.cfg, torch.Generator().manual_seed(self.cfg.seed)
        bodies = [random_body(cfg, gen) for _ in range(cfg.bodies)]
        rows = self._rows = []
        for i, arm in enumerate(bar(bodies, desc="bodies", unit="body", show=progress)):
            dist = reach_body(arm, cfg, cfg.seed * 1000 + i)
            within = (dist < cfg.tolerance).nonzero()
            rows.append({"links": len(arm.body.lengths), "final": float(dist[-1]), "first": int(within[0]) if len(within) else -1})
        return self.summarise(rows, out_dir), [Path(out_dir) / "bodies.json"]

    def progress(self) -> dict:
        """The bodies done so far and their steps (for a run that stops early)."""
        done = len(self._rows)
        return {"bodies": done, "steps": done * self.cfg.steps}

    def summarise(self, rows: list[dict], out_dir: Path) -> dict:
        ok = [r for r in rows if r["final"] < self.cfg.tolerance]
        steps = sorted(r["first"] for r in ok)
        by_links = {n: sum(r["final"] < self.cfg.tolerance for r in rows if r["links"] == n) for n in sorted({r["links"] for r in rows})}
        (Path(out_dir) / "bodies.json").write_text(json.dumps(rows, indent=1))
        return {
            "bodies": len(rows),
            "torque": self.cfg.torque,
            "success_rate": len(ok) / len(rows),
            "median_steps": steps[len(steps) // 2] if steps else -1,
            "final_distance_median": sorted(r["final"] for r in rows)[len(rows) // 2],
            "successes_by_links": {str(n): f"{k}/{sum(r['links'] == n for r in rows)}" for n, k in by_links.items()},
        }


__all__ = ["RandomBodiesConfig", "RandomBodiesTask", "random_body", "reach_body"]
