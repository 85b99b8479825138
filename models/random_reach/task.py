"""``random_reach``: build one IE arm per trial, and measure the success rate."""

from __future__ import annotations

import dataclasses

from pcaif.metrics import first_step_within, obstacle_clearance
from pcaif.plotting import Curve, Panel, panel_figure

from .._ie import IEArmTask
from .config import RandomReachConfig
from .world import random_scenes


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
