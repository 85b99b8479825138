"""``sequence``: build the hybrid agent and its plant, and measure the order of the touches."""

from __future__ import annotations

import torch

from pcaif import (
    Sensor,
    SensorMap,
)
from pcaif.bodies import proprio_pathway
from pcaif.hybrid import HybridAgent
from pcaif.plotting import Curve, Panel, joint_arm_scene, panel_figure
from pcaif.rollout import section

from .._common import ArmTask
from .config import SequenceConfig
from .model import TARGETS, discrete_model, hybrid_arm, sequence_planner
from .world import sequence_world


class SequenceTask(ArmTask):
    name = "sequence"
    summary = "4-DoF arm: touch three targets in the order of a discrete model's preferences C (fig:interface)"
    config_cls = SequenceConfig

    def build(self):
        cfg = self.cfg
        arm, levels = hybrid_arm(cfg)
        plant = sequence_world(cfg)
        self.planner = sequence_planner(discrete_model(cfg), cfg.horizon, cfg.gamma, plant.contact, levels, cfg.window)
        _, proprio_sensor, action_map = proprio_pathway(cfg.proprio, cfg.dt, "arm", len(cfg.lengths))
        vision = Sensor(["hand", *TARGETS], "arm", "vision", scale=1 / sum(cfg.lengths), stack=True)
        agent = HybridAgent(
            [arm],
            levels=levels,
            interface=self.planner,
            dt=cfg.dt,
            sensors=SensorMap([proprio_sensor, vision]),
            action_map=action_map,
            dt_action=cfg.proprio.dt_action,
        )
        return agent, plant

    # ------------------------------------------------------------------ metrics
    def first_touches(self, data) -> torch.Tensor:
        """``(B, 3)`` step of each target's first touch, in the order of ``C`` (−1: never)."""
        info = section(data, "info")
        touched = torch.stack([info[f"touch_t{k}"][..., 0] for k in self.cfg.order], -1) > 0.5  # (T, B, 3)
        first = touched.int().argmax(0)
        return torch.where(touched.any(0), first, torch.full_like(first, -1))

    def metrics(self, data):
        first = self.first_touches(data)  # (B, 3)
        done = (first >= 0).all(-1)
        success = done & (first[:, 1:] > first[:, :-1]).all(-1)
        gaps = torch.diff(first.float(), dim=-1, prepend=torch.zeros(first.shape[0], 1))  # (B, 3)
        ok = success.unsqueeze(-1).float()
        return {
            "success": float(success.float().mean()),
            "steps_per_target": (gaps * ok).sum(0).div(ok.sum().clamp_min(1)).tolist() if success.any() else None,
            "first_touch": first.float().mean(0).tolist(),
            "replans": float(self.planner.replans.float().mean()) if hasattr(self, "planner") else None,
        }

    def step_metrics(self, t, out, obs, info):
        return {f"hand_{k}_dist": (info["hand"] - info[k]).norm(dim=-1) for k in TARGETS}

    # ------------------------------------------------------------------ plots
    def plot(self, data, out_dir):
        info, cfg = section(data, "info"), self.cfg
        panels = [
            Panel(
                "distance",
                [Curve(f"|hand − {k}|", (info["hand"][:, 0] - info[k][:, 0]).norm(dim=-1)) for k in TARGETS],
                hlines=[cfg.touch_radius],
                vlines=[(cfg.move_step, f"t{cfg.move_target} moved")],
            ),
            Panel(
                "hidden causes",
                [Curve(f"v {name}", data["categorical/goal"][:, 0, m]) for m, name in enumerate(("stay", *TARGETS))],
            ),
            Panel("contact", [Curve("contact (0 none)", info["contact"][:, 0, 0])]),
        ]
        return [panel_figure(out_dir, "sequence.png", panels, figsize=(7, 8))]

    def scene(self, data, t):
        colours = ("tab:red", "tab:green", "tab:orange")
        objects = [(data[f"info/{k}"][t, 0], "ball", self.cfg.touch_radius / 2, c) for k, c in zip(TARGETS, colours, strict=True)]
        goal = ("stay", *TARGETS)[int(data["categorical/goal"][t, 0].argmax())]
        return joint_arm_scene(data, t, self.cfg.lengths, objects=objects, text=f"t={t} goal={goal}")
