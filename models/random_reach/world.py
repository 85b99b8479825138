"""The random scenes of ``random_reach``: targets (and obstacles) drawn from a seeded generator."""

from __future__ import annotations

import math

import torch

from pcaif.config import ConfigError
from pcaif.kinematics import tree_forward_kinematics
from pcaif.metrics import segment_clearance

from .config import RandomReachConfig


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
