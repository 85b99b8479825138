"""``reach``: a 1-DoF agent reaches a target angle with the attractor ``f = ρ − x`` (``fig:example_reaching``)."""

from __future__ import annotations

import dataclasses
import math

import torch

from pcaif import Agent, ArmWorld, Attractor, Precision, SensorMap, Task, Unit
from pcaif.bodies import proprio_noise, proprio_pathway
from pcaif.metrics import first_step_within
from pcaif.plotting import save_figure, subplots
from pcaif.rollout import GradientRecorder

from ._common import ArmTaskConfig

LENGTH = 100.0  #: drawing only: the task is about the angle


@dataclasses.dataclass
class ReachConfig(ArmTaskConfig):
    """Attributes:
    rho_deg: target angle ``ρ``.
    belief_init_deg: initial belief ``μₓ``; arm_init_deg: initial real angle.
    pi_dynamics: ``Πₓ`` of the attractor. The prior ``Π_η,x`` is 0 in the paper: no prior term.
    tolerance_deg: threshold of ``steps_to_1deg``.
    """

    rho_deg: float = 120.0
    belief_init_deg: float = -40.0
    arm_init_deg: float = 0.0
    pi_dynamics: float = 2.0
    tolerance_deg: float = 1.0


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
            [LENGTH], [cfg.arm_init_deg], dt=cfg.dt, noise=proprio_noise(cfg.proprio), batch_size=cfg.batch_size, device=cfg.device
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
        deg = torch.rad2deg
        mu = data["mu_x/arm"][:, 0]  # (T, K, 1)
        fig, ax = subplots(3)
        ax[0].plot(deg(data["info/joint_angles"][:, 0, 0]), label="x (real)")
        ax[0].plot(deg(mu[:, 0, 0]), "--", label="μ_x")
        ax[0].axhline(self.cfg.rho_deg, color="r", lw=0.8, label="ρ")
        ax[0].set_ylabel("angle (deg)")
        ax[1].plot(deg(mu[:, 1, 0]), label="μ_x'")
        ax[1].plot(deg(torch.diff(mu[:, 0, 0], prepend=mu[:1, 0, 0]) / self.cfg.dt), "--", label="dμ_x/dt")
        ax[1].set_ylabel("deg / time")
        # the components of the update (fig:example_reaching b, bottom)
        ax[2].plot(deg(mu[:, 1, 0]), label="μ_x'")
        ax[2].plot(deg(data["grad/arm/arm/lik_proprio"][:, 0, 0, 0]), label="∂g ᵀ Π_o ε_o (0th order)")
        ax[2].plot(deg(data["grad/arm/arm/dynamics"][:, 0, 0, 0]), label="∂f ᵀ Π_x ε_x (0th order)")
        ax[2].plot(deg(data["grad/arm/arm/dynamics"][:, 0, 1, 0]), label="−Π_x ε_x (1st order)")
        ax[2].set_ylabel("deg / time")
        ax[2].set_xlabel("step")
        for a in ax:
            a.legend(loc="best", fontsize=7)
        return [save_figure(fig, out_dir, "reach.png")]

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
