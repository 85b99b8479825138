"""``track``: build the 1-DoF agent that tracks a moving target, and measure its lag."""

from __future__ import annotations

import math

import torch

from pcaif import Agent, Attractor, Likelihood, Precision, Sensor, SensorMap, Task, Unit
from pcaif.bodies import proprio_pathway
from pcaif.plotting import Curve, Panel, panel_figure
from pcaif.rollout import section

from .config import LENGTH, TrackConfig
from .model import cause_angle
from .world import track_world


class TrackTask(Task):
    name = "track"
    summary = "1-DoF tracking of a rotating target encoded as a hidden cause (fig:example_tracking)"
    config_cls = TrackConfig
    extent = 1.2 * LENGTH

    def build(self):
        cfg = self.cfg
        kv = cfg.cause_orders
        likelihood, sensor, action_map = proprio_pathway(cfg.proprio, cfg.dt, "arm", 1)
        target_pi = torch.tensor([cfg.pi_target, cfg.pi_target_vel][:kv]).view(kv, 1)
        unit = Unit(
            "arm",
            (1,),
            orders=2,
            init_state=math.radians(cfg.belief_init_deg),
            dynamics=Attractor(gain=cfg.attractor_gain),
            dynamics_precision=Precision(cfg.pi_dynamics, name="arm/dynamics"),
            likelihoods={
                "proprio": likelihood,
                "target": Likelihood(cause_angle, Precision(target_pi, name="arm/target"), linear=True),
            },
            cause_shape=(1,),
            cause_orders=kv,
            init_cause=math.radians(cfg.belief_init_deg),
            batch_size=cfg.batch_size,
        )
        sensors = SensorMap([sensor, Sensor("target_angle", "arm", "target", orders=kv, dt=cfg.dt)])
        agent = Agent([unit], dt=cfg.dt, sensors=sensors, action_map=action_map, dt_action=cfg.proprio.dt_action)
        return agent, track_world(cfg)

    @staticmethod
    def _lag_deg(info):
        return torch.rad2deg(info["target_angle"][..., 0] - info["joint_angles"][..., 0]).abs()

    def step_metrics(self, t, out, obs, info):
        return {"lag_deg": self._lag_deg(info)}

    def metrics(self, data):
        lag = self._lag_deg(section(data, "info"))  # (T, B)
        half = lag[lag.shape[0] // 2 :]
        return {
            "mean_abs_lag_deg": float(half.mean()),
            "max_abs_lag_deg_second_half": float(half.max()),
            "final_lag_deg": float(lag[-1].mean()),
        }

    def plot(self, data, out_dir):
        deg, mu_x, mu_v = torch.rad2deg, data["mu_x/arm"][:, 0], data["mu_v/arm"][:, 0]  # (T, K, 1), (T, Kv, 1)
        velocities = [Curve("μ_x'", deg(mu_x[:, 1, 0]))] + (
            [Curve("μ_v'", deg(mu_v[:, 1, 0]), "--")] if mu_v.shape[1] > 1 else []
        )
        panels = [
            Panel(
                "angle (deg)",
                [
                    Curve("x (real)", deg(data["info/joint_angles"][:, 0, 0])),
                    Curve("μ_x", deg(mu_x[:, 0, 0]), "--"),
                    Curve("v (target)", deg(data["info/target_angle"][:, 0, 0])),
                    Curve("μ_v", deg(mu_v[:, 0, 0]), ":"),
                ],
            ),
            Panel("deg / time", velocities),
            Panel("lag (deg)", [Curve("|target − arm|", self._lag_deg(section(data, "info"))[:, 0])]),
        ]
        return [panel_figure(out_dir, "track.png", panels)]

    def scene(self, data, t):
        return {
            "arms": [(data["info/joints"][t, 0], {"color": "tab:blue"})],
            "objects": [(data["info/target"][t, 0], "ball", 6.0, "tab:red")],
            "text": f"t={t}",
        }
