"""``affordances``: build the agent (arm and touch units) and its plant, and measure the touch and the tracking."""

from __future__ import annotations

import torch

from pcaif import Agent, Sensor, SensorMap
from pcaif.bodies.arm import ReachSensor
from pcaif.bodies.touch import touch_unit
from pcaif.plotting import Curve, Panel, joint_arm_scene, panel_figure
from pcaif.rollout import section

from .._common import ArmTask
from .config import AffordancesConfig
from .model import OBJECTS, arm_unit
from .world import scene_plant


class AffordancesTask(ArmTask):
    name = "affordances"
    summary = "3-DoF arm: touch a moving ball, then track a moving square (fig:example_modulation)"
    config_cls = AffordancesConfig

    def build(self):
        cfg = self.cfg
        scale = float(sum(cfg.lengths))
        arm, proprio_sensor, action_map = arm_unit(cfg, scale)
        sensors = [
            proprio_sensor,
            ReachSensor(["hand", *OBJECTS], "arm", "vision", scale=1 / scale, stack=True, reach=1.0),  # seen within reach
            Sensor("touch_ball", "touch", "touch"),
        ]
        agent = Agent(
            [arm, touch_unit(cfg.touch, cfg.batch_size)],
            dt=cfg.dt,
            sensors=SensorMap(sensors),
            action_map=action_map,
            dt_action=cfg.proprio.dt_action,
        )
        return agent, scene_plant(cfg)

    @staticmethod
    def _distances(info):
        return {name: (info["hand"] - info[name]).norm(dim=-1) for name in OBJECTS}  # each (..., B)

    def step_metrics(self, t, out, obs, info):
        return {f"hand_{k}_dist": v for k, v in self._distances(info).items()}

    def metrics(self, data):
        info = section(data, "info")
        dist = self._distances(info)  # (T, B)
        touched = dist["ball"] < self.cfg.touch_radius
        first = torch.where(touched.any(0), touched.int().argmax(0), torch.full(touched.shape[1:], -1))
        last50 = dist["square"][-50:].mean(0)  # (B,)
        return {
            "ball_touched_step": int(first.max()) if (first >= 0).all() else -1,
            "ball_touched_fraction": float((first >= 0).float().mean()),
            "mean_hand_square_dist_last50": float(last50.mean()),
            "max_hand_square_dist_last50": float(dist["square"][-50:].max()),
        }

    def plot(self, data, out_dir):
        info, causes, mu = section(data, "info"), data["mu_v/arm"][:, 0, 0], data["mu_x/arm"][:, 0, 0]  # (T, M), (T, N, J)
        dist = self._distances(info)
        panels = [
            Panel(
                "distance",
                [Curve("|hand − ball|", dist["ball"][:, 0]), Curve("|hand − square|", dist["square"][:, 0])],
                hlines=[self.cfg.touch_radius],
            ),
            Panel("hidden causes", [Curve(f"μ_v,{name}", causes[:, m]) for m, name in enumerate(OBJECTS)]),
            Panel(
                "attractors",
                [
                    Curve(f"e_i,{name} (joint 1, deg)", torch.rad2deg(mu[:, m + 1, 0] - mu[:, 0, 0]))
                    for m, name in enumerate(OBJECTS)
                ],
            ),
            Panel("touch", [Curve("o_t", info["touch_ball"][:, 0, 0]), Curve("μ_t", data["mu_x/touch"][:, 0, 0, 0], "--")]),
        ]
        return [panel_figure(out_dir, "affordances.png", panels, figsize=(7, 9))]

    def scene(self, data, t):
        r = self.cfg.touch_radius / 2
        objects = [(data["info/ball"][t, 0], "ball", r, "tab:red"), (data["info/square"][t, 0], "square", r, "tab:gray")]
        return joint_arm_scene(data, t, self.cfg.lengths, entities=3, objects=objects)
