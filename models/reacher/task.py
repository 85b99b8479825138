"""``reacher``: the IE arm on Gymnasium's MuJoCo ``Reacher-v5``, beside a classical IK + PD controller."""

from __future__ import annotations

import dataclasses

import numpy as np

from pcaif.bodies import build_ie_arm, start_at
from pcaif.plotting import Curve, Panel, panel_figure

from .._ie import IEArmTask
from .baseline import IKPDController, run_episodes
from .config import ReacherConfig
from .world import PHYSICAL_STEP, ReacherWorld


def actuator_constants(model, dt: float) -> dict[str, list[float]]:
    """Inertia (the diagonal of MuJoCo's mass matrix at ``qpos0``, armature included), damping and gear of the
    two arm joints, in the agent's time units (one plant step is ``dt``: ``τ = PHYSICAL_STEP / dt`` seconds)."""
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass)
    tau = PHYSICAL_STEP / dt
    return {
        "inertia": [float(mass[j, j]) for j in range(2)],
        "damping": [float(model.dof_damping[j]) * tau for j in range(2)],
        "gear": [float(model.actuator_gear[j, 0]) * tau**2 for j in range(2)],
    }


class ReacherTask(IEArmTask):
    name = "reacher"
    summary = "Gymnasium Reacher-v5 (MuJoCo, torque-driven): 100 episodes as one batch, beside an IK + PD controller"
    config_cls = ReacherConfig

    def build(self):
        from pcaif.bodies import body_from_mujoco
        from pcaif.plants import GymPlant, reacher_observation

        cfg, dt = self.cfg, self.cfg.integrator.dt
        env = GymPlant("Reacher-v5", cfg.batch_size, seed=cfg.seed, observation=reacher_observation, device=cfg.device)
        model = env.env.envs[0].unwrapped.model
        body = body_from_mujoco(model, tip="fingertip")
        world = ReacherWorld(env, body, dt)
        first = world.reset(cfg.seed)
        limits = [[max(lo, -180.0), min(hi, 180.0)] for lo, hi in body.spec.limits_deg]
        lengths, self.learned = list(body.spec.lengths), None
        if cfg.learn_kinematics:  # the lengths from random-action data instead of the MuJoCo model's
            from .learned import collect_random_actions, learn_lengths

            steps = cfg.learn_steps - cfg.learn_steps % 10
            learned, self.learned = learn_lengths(collect_random_actions(steps, seed=cfg.seed), true_lengths=lengths)
            lengths = learned.tolist()
        self.arm_cfg = dataclasses.replace(
            cfg,
            body=dataclasses.replace(cfg.body, lengths=lengths, init_deg=[0.0, 0.0], limits_deg=limits, links=[]),
            targets=[{"name": "target", "start": first["target"].tolist()}],
            actuator=dataclasses.replace(cfg.actuator, **actuator_constants(model, dt)),
        )
        arm = build_ie_arm(self.arm_cfg, cfg.integrator, batch_size=cfg.batch_size, seed=cfg.seed, device=cfg.device)
        self.target_links = arm.target_links
        start_at(arm.agent, first["joint_angles"])  # the episode starts where the arm is seen
        return arm.agent, world

    def metrics(self, data):
        cfg = self.cfg
        returns = data["info/reward"].sum(0)  # (B,)
        final = -data["info/reward_dist"][-1]  # the distance after the last step
        out = {"episodes": cfg.batch_size, "mean_return": float(returns.mean()), "std_return": float(returns.std())}
        out["mean_final_distance"] = float(final.mean())
        out["mean_control_cost"] = float(-data["info/reward_ctrl"].sum(0).mean())
        if self.learned is not None:
            out["length_error_rel_max"] = self.learned["length_error_rel_max"]
            out["learned_lengths"] = self.learned["lengths"]
        if cfg.baseline:
            base = run_episodes(IKPDController(), range(cfg.seed, cfg.seed + cfg.batch_size), steps=cfg.steps)
            out["baseline_mean_return"] = base["mean_return"]
            out["baseline_mean_final_distance"] = base["mean_final_distance"]
        return out

    def plot(self, data, out_dir):
        dist = -data["info/reward_dist"]  # (T, B)
        curves = [Curve("", dist[:, b], options={"lw": 0.5, "alpha": 0.5}) for b in range(min(dist.shape[1], 20))]
        curves.append(Curve("mean", dist.mean(1), options={"lw": 2.0, "color": "k"}))
        panels = [
            Panel("|fingertip − target| (m)", curves, log=True),
            Panel("|a|²", [Curve("mean", -data["info/reward_ctrl"].mean(1))]),
        ]
        return [panel_figure(out_dir, "reacher.png", panels, figsize=(7, 5))]

    def scene(self, data, t):
        return {}
