"""``reach``: build the 1-DoF agent and its arm, and measure the reach."""

from __future__ import annotations

import math

import torch

from pcaif import Agent, ArmWorld, Attractor, Precision, SensorMap, Task, Unit
from pcaif.bodies import proprio_noise, proprio_pathway
from pcaif.metrics import first_step_within
from pcaif.plotting import Curve, Panel, panel_figure
from pcaif.rollout import GradientRecorder

from .config import LENGTH, ReachConfig


class ReachTask(Task):
    name = "reach"
    summary = "1-DoF reaching of a fixed angle with a dynamics attractor (fig:example_reaching)"
    config_cls = ReachConfig
    extent = 1.2 * LENGTH

    def build(self):
        cfg = self.cfg
        likelihood, sensor, action_map = proprio_pathway(cfg.proprio, cfg.dt, "arm", 1)
        unit = Unit(
            "arm",
            (1,),
            orders=2,
            init_state=math.radians(cfg.belief_init_deg),
            dynamics=Attractor(target=math.radians(cfg.rho_deg)),
            dynamics_precision=Precision(cfg.pi_dynamics, name="arm/dynamics"),
            likelihoods={"proprio": likelihood},
            batch_size=cfg.batch_size,
        )
        agent = Agent([unit], dt=cfg.dt, sensors=SensorMap([sensor]), action_map=action_map, dt_action=cfg.proprio.dt_action)
        plant = ArmWorld(
            [LENGTH],
            [cfg.arm_init_deg],
            dt=cfg.dt,
            noise=proprio_noise(cfg.proprio),
            batch_size=cfg.batch_size,
            device=cfg.device,
        )
        return agent, plant

    def callbacks(self):
        return [GradientRecorder("arm")]

    def _error_deg(self, data):
        return torch.rad2deg(data["info/joint_angles"][..., 0] - math.radians(self.cfg.rho_deg)).abs()  # (T, B)

    def step_metrics(self, t, out, obs, info):
        return {"error_deg": torch.rad2deg(info["joint_angles"][:, 0] - math.radians(self.cfg.rho_deg)).abs()}

    def metrics(self, data):
        err = self._error_deg(data)
        first = first_step_within(err, self.cfg.tolerance_deg)
        return {"final_error_deg": float(err[-1].mean()), "steps_to_1deg": int(first.max()) if (first >= 0).all() else -1}

    def plot(self, data, out_dir):
        deg, mu = torch.rad2deg, data["mu_x/arm"][:, 0]  # (T, K, 1)
        grad = lambda term, order: deg(data[f"grad/arm/arm/{term}"][:, 0, order, 0])  # noqa: E731
        velocity = Curve("μ_x'", deg(mu[:, 1, 0]))
        panels = [
            Panel(
                "angle (deg)",
                [Curve("x (real)", deg(data["info/joint_angles"][:, 0, 0])), Curve("μ_x", deg(mu[:, 0, 0]), "--")],
                hlines=[self.cfg.rho_deg],
            ),
            Panel(
                "deg / time", [velocity, Curve("dμ_x/dt", deg(torch.diff(mu[:, 0, 0], prepend=mu[:1, 0, 0]) / self.cfg.dt), "--")]
            ),
            # the components of the update (fig:example_reaching b, bottom)
            Panel(
                "deg / time",
                [
                    velocity,
                    Curve("∂g ᵀ Π_o ε_o (0th order)", grad("lik_proprio", 0)),
                    Curve("∂f ᵀ Π_x ε_x (0th order)", grad("dynamics", 0)),
                    Curve("−Π_x ε_x (1st order)", grad("dynamics", 1)),
                ],
            ),
        ]
        return [panel_figure(out_dir, "reach.png", panels)]

    def scene(self, data, t):
        from pcaif import planar_forward_kinematics

        lengths = torch.tensor([LENGTH])
        belief = planar_forward_kinematics(data["mu_x/arm"][t, 0, 0, :1], lengths)
        target = planar_forward_kinematics(torch.tensor([math.radians(self.cfg.rho_deg)]), lengths)[-1]
        return {
            "arms": [(data["info/joints"][t, 0], {"color": "tab:blue"}), (belief, {"color": "tab:cyan", "linestyle": "--"})],
            "objects": [(target, "ball", 6.0, "tab:red")],
            "text": f"t={t}",
        }
