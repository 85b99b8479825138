"""Figures computed from a recorded run (:class:`~pcaif.Recorder` data), shared by the tasks."""

from __future__ import annotations

import torch

from .bodies.ie_arm import OBSTACLE_RADIUS, IEArmSettings
from .kinematics import closest_points_on_segments
from .rollout import section

__all__ = ["first_step_within", "obstacle_clearance", "reach_metrics", "segment_clearance"]


def first_step_within(error: torch.Tensor, tol: float) -> torch.Tensor:
    """``(T, B)`` errors → ``(B,)`` first step from which the error stays below ``tol`` (−1 if never)."""
    ok = error < tol
    stays = torch.flip(torch.cummin(torch.flip(ok.int(), [0]), dim=0).values, [0]).bool()
    first = torch.argmax(stays.int(), dim=0)
    return torch.where(stays.any(0), first, torch.full_like(first, -1))


def segment_clearance(joints_start: torch.Tensor, joints_end: torch.Tensor, point: torch.Tensor) -> torch.Tensor:
    """Distance from ``point (..., 2)`` to each segment ``[start, end] (..., L, 2)``: ``(..., L)``."""
    _, closest = closest_points_on_segments(joints_start, joints_end, point.unsqueeze(-2))
    return (point.unsqueeze(-2) - closest).norm(dim=-1)


def obstacle_clearance(arm: IEArmSettings, data: dict) -> torch.Tensor:
    """``(B,)`` smallest distance over the run between the real body's segments and any obstacle's edge."""
    parents = torch.tensor(arm.body.spec().parents) + 1
    ends, joints = data["info/ends"], data["info/joints"]  # (T, B, L, 2), (T, B, L + 1, 2)
    starts = joints.index_select(2, parents)
    clear = []
    for o in arm.obstacles:
        edge = segment_clearance(starts, ends, data[f"info/{o['name']}"]) - o.get("radius", OBSTACLE_RADIUS)  # (T, B, L)
        clear.append(edge.min(-1).values.min(0).values)
    return torch.stack(clear).min(0).values


def reach_metrics(arm: IEArmSettings, data: dict, target_links: list[int]) -> dict:
    """Distances of the chosen links to their targets, reaching steps and clearance from obstacles."""
    info = section(data, "info")
    ends = info["ends"]  # (T, B, L, 2)
    out = {}
    errors = [(ends[:, :, target_links[c]] - info[t["name"]]).norm(dim=-1) for c, t in enumerate(arm.targets)]  # (T, B) each
    if errors:
        err = torch.stack(errors, -1)  # (T, B, targets)
        worst = err.max(-1).values
        first = first_step_within(worst, arm.reach_tolerance)
        out["final_error"] = float(err[-1].max(-1).values.mean())
        out["final_errors"] = [float(e) for e in err[-1].mean(0)]
        out["steps_to_reach"] = int(first.max()) if (first >= 0).all() else -1
        out["reached_fraction"] = float((first >= 0).float().mean())
    if arm.obstacles:
        out["min_clearance"] = float(obstacle_clearance(arm, data).min())
    return out
