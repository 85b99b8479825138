"""``random_reach``: a 4-DoF IE arm reaches random targets drawn inside its joint limits (DESIGN.md §5).

Described in ``docs/tasks.md``.
"""

from __future__ import annotations

import dataclasses
import math

import torch

from pcaif.config import ConfigError
from pcaif.kinematics import tree_forward_kinematics
from pcaif.metrics import first_step_within, obstacle_clearance, segment_clearance
from pcaif.plotting import Curve, Panel, panel_figure

from ._ie import IEArmConfig, IEArmTask

MODES = ("static", "moving", "avoid")


@dataclasses.dataclass
class RandomReachConfig(IEArmConfig):
    """Attributes:
    mode: ``static``, ``moving`` or ``avoid``.
    target_limits_deg: ``(L, 2)`` ranges of the random postures whose hand positions are the targets.
    target_speed: speed of a moving target (plant units per step); target_box: half-side of its box.
    obstacle_fraction: where the obstacle sits on the hand–target line (``avoid``); obstacle_radius: its size.
    success_tolerance: hand–target distance that counts as a success.

    ``configs/random_reach.yaml`` sets a stiffer IE link in more substeps, a stronger pull, a faster reflex
    arc and a more trusted target velocity than the other IE tasks, and enables the posture planner
    (it acts only with an obstacle: the obstacle sits in the middle of the hand's straight way, where
    attraction and repulsion alone balance or cross it).
    """

    mode: str = "static"
    target_limits_deg: list[list[float]] = dataclasses.field(
        default_factory=lambda: [[0.0, 180.0], [-10.0, 120.0], [-10.0, 120.0], [-60.0, 60.0]]
    )
    target_speed: float = 1.0
    target_box: float = 60.0
    obstacle_fraction: float = 0.5
    obstacle_radius: float = 20.0
    success_tolerance: float = 7.5

    def check(self) -> None:
        if self.mode not in MODES:
            raise ConfigError(f"mode must be one of {MODES}, got '{self.mode}'")
        self.require_length(len(self.body.spec()), "target_limits_deg")
        for j, (lo, hi) in enumerate(self.target_limits_deg):
            if not lo < hi:
                raise ConfigError(f"target_limits_deg[{j}]: need min < max, got [{lo}, {hi}]")
        self.require_positive("target_box", "success_tolerance", "obstacle_radius")
        if self.mode == "moving" and math.sqrt(2) * self.target_box >= 0.9 * sum(self.body.spec().lengths):
            raise ConfigError(f"target_box {self.target_box} is too large for this arm: its corners would be out of reach")
        if not 0.0 < self.obstacle_fraction < 1.0:
            raise ConfigError(f"obstacle_fraction must be in (0, 1), got {self.obstacle_fraction}")
        super().check()


def random_scenes(cfg: RandomReachConfig) -> tuple[list[dict], list[dict]]:
    """Targets (and obstacles) of every trial, drawn from a generator seeded by ``cfg.seed``.

    In ``avoid`` mode a trial whose obstacle would touch the arm in its start posture (a collision before
    any move) is drawn again, up to 100 times.
    """
    gen = torch.Generator().manual_seed(cfg.seed)
    body = cfg.body.spec()
    lim = torch.tensor(cfg.target_limits_deg, dtype=torch.float64)
    lengths, ancestors = torch.tensor(body.lengths, dtype=torch.float64), body.ancestors.double()
    start_joints = tree_forward_kinematics(torch.deg2rad(torch.tensor(body.init_deg, dtype=torch.float64)), lengths, ancestors)
    start_joints = torch.cat([torch.zeros(1, 2, dtype=torch.float64), start_joints[1]])  # (L + 1, 2)
    start = start_joints[-1]

    def draw(n: int) -> tuple[torch.Tensor, torch.Tensor]:
        u = torch.rand((n, len(body)), generator=gen, dtype=torch.float64)
        postures = torch.deg2rad(lim[:, 0] + u * (lim[:, 1] - lim[:, 0]))
        goal = tree_forward_kinematics(postures, lengths, ancestors)[1][:, -1]  # (n, 2)
        return goal, start + cfg.obstacle_fraction * (goal - start)

    goal, centre = draw(cfg.batch_size)
    if cfg.mode == "avoid":
        parents = torch.tensor(body.parents) + 1
        for _ in range(100):
            clear = segment_clearance(start_joints[parents], start_joints[1:], centre).min(-1).values - cfg.obstacle_radius
            bad = (clear <= 0).nonzero().flatten()
            if len(bad) == 0:
                break
            goal[bad], centre[bad] = draw(len(bad))
        else:
            raise ConfigError("random_reach: could not draw obstacles clear of the start posture in 100 tries")
    if cfg.mode == "moving":
        # the box must stay within reach: pull its centre toward the base until the far corners are
        # within 90 % of the arm's length (a target out of reach says nothing about tracking)
        room = 0.9 * float(lengths.sum()) - math.sqrt(2) * cfg.target_box
        goal = goal * (room / goal.norm(dim=-1, keepdim=True)).clamp(max=1.0)
    target = {"name": "target", "start": goal.tolist(), "link": -1}
    if cfg.mode == "moving":
        heading = 2 * math.pi * torch.rand(cfg.batch_size, generator=gen, dtype=torch.float64)
        velocity = cfg.target_speed * torch.stack([heading.cos(), heading.sin()], -1)
        target["velocity"] = velocity.tolist()
        target["bounds"] = torch.cat([goal - cfg.target_box, goal + cfg.target_box], -1).tolist()
    obstacles = []
    if cfg.mode == "avoid":
        obstacles.append({"name": "obstacle", "start": centre.tolist(), "radius": cfg.obstacle_radius})
    return [target], obstacles


class RandomReachTask(IEArmTask):
    name = "random_reach"
    summary = "4-DoF IE arm: random reachable targets, one per batch element; --set mode=static|moving|avoid"
    config_cls = RandomReachConfig

    def arm_config(self) -> RandomReachConfig:
        targets, obstacles = random_scenes(self.cfg)
        return dataclasses.replace(self.cfg, targets=targets, obstacles=obstacles)

    def step_metrics(self, t, out, obs, info):
        return {"hand_target_dist": (info["ends"][:, -1] - info["target"]).norm(dim=-1)}

    def metrics(self, data):
        cfg = self.arm_cfg
        ends, target = data["info/ends"], data["info/target"]
        dist = (ends[:, :, -1] - target).norm(dim=-1)  # (T, B)
        ok = dist[-1] < cfg.success_tolerance
        out = {"mode": cfg.mode, "trials": cfg.batch_size}
        if cfg.obstacles:
            clearance = obstacle_clearance(cfg, data)
            out["collisions"] = int((clearance <= 0).sum())
            out["min_clearance"] = float(clearance.min())
            ok = ok & (clearance > 0)
        first = first_step_within(dist, cfg.success_tolerance)
        out["success_rate"] = float(ok.float().mean())
        out["mean_steps_to_reach"] = float(first[ok].float().mean()) if ok.any() else -1.0
        out["final_error_median"] = float(dist[-1].median())
        return out

    def plot(self, data, out_dir):
        dist = (data["info/ends"][:, :, -1] - data["info/target"]).norm(dim=-1)  # (T, B)
        curves = [Curve("", dist[:, b], options={"lw": 0.7}) for b in range(dist.shape[1])]
        panels = [Panel("|hand − target| (every trial)", curves, hlines=[self.cfg.success_tolerance], log=True)]
        return [panel_figure(out_dir, "random_reach.png", panels, figsize=(7, 3.5))]


__all__ = ["RandomReachConfig", "RandomReachTask", "random_scenes"]
