"""The generative models of ``two_agents``: each agent's IE hierarchy over itself and the other, and the group."""

from __future__ import annotations

import dataclasses
import math

import torch

from pcaif import Agent, AgentGroup, Likelihood, Precision, Sensor, SensorMap
from pcaif.bodies import proprio_pathway
from pcaif.hierarchy import LinkAttractor, PlanarIE, SumDynamics, ie_units
from pcaif.kinematics import BodySpec

from .config import TwoAgentsConfig
from .world import forest


def build_member(cfg: TwoAgentsConfig, prefix: str, own, own_abs_deg, other, other_abs_deg, base, other_base, goal: int) -> Agent:
    """One agent's IE model of itself and of the other, in its frame (base at ``base``, axes of the world).

    ``own_abs_deg``/``other_abs_deg``: the chains' joint angles with the first one in the world's axes;
    ``other_base``: where the other's base is; ``goal``: the other's link whose end the own hand reaches.
    """
    delta = torch.tensor(other_base) - torch.tensor(base)
    mount = math.degrees(math.atan2(float(delta[1]), float(delta[0])))
    # angles are relative to the parent link, so only the first angle of the other's chain changes frame
    other_deg = [other_abs_deg[0] - mount] + list(other_abs_deg[1:])
    body = BodySpec(forest(own, own_abs_deg, float(delta.norm()), mount, other, other_deg))
    scale, n, links = cfg.length_unit, len(own), len(body)
    ie = PlanarIE(
        BodySpec([dataclasses.replace(link, length=link.length / scale) for link in body.links]),
        base=(base[0] / scale, base[1] / scale, 0.0),
    )
    names = (f"{prefix}_intrinsic", f"{prefix}_extrinsic")
    proprio, proprio_sensor, action_map = proprio_pathway(cfg.proprio, cfg.dt, names[0], n)
    pi_vision = torch.full((1, links, 1), cfg.pi_vision_other)
    pi_vision[:, :n] = cfg.pi_vision
    vision = Likelihood(lambda x, v: x[:, 0, :, :2], Precision(pi_vision, name=f"{names[1]}/vision"), linear=True)
    pi_dyn = torch.full((1, 1, links, 4), cfg.attractor.pi_free)
    pi_dyn[..., 2:] = cfg.attractor.pi_orientation
    pi_dyn[0, 0, n - 1, :2] = cfg.attractor.pi
    unit_i, unit_e = ie_units(
        ie,
        torch.deg2rad(torch.tensor(body.init_deg)).unsqueeze(0),
        Precision(cfg.ie.pi_extrinsic, name=f"{names[1]}/ie"),
        names=names,
        link_orders=2,
        intrinsic={"likelihoods": {"proprio": proprio}},
        extrinsic={
            "likelihoods": {"vision": vision},
            "dynamics": SumDynamics([LinkAttractor(n - 1, n + 1 + goal, cfg.attractor.gain)]),
            "dynamics_precision": Precision(pi_dyn, name=f"{names[1]}/dynamics"),
        },
        batch_size=cfg.batch_size,
    )
    # the proprioceptive likelihood reads the own joints only: the first n angles of the forest
    proprio.g = lambda x, v, n=n: x[:, 0, :n]
    sensors = SensorMap([proprio_sensor, Sensor("ends", names[1], "vision", scale=1 / scale)])
    return Agent(
        [unit_i, unit_e],
        dt=cfg.dt,
        sensors=sensors,
        action_map=action_map,
        dt_action=cfg.proprio.dt_action,
        substeps=cfg.integrator.substeps,
    )


def agent_group(cfg: TwoAgentsConfig) -> AgentGroup:
    """Agents ``a`` and ``b``, each seeing the plant's observations in its own order and driving its own joints."""
    na, nb = len(cfg.lengths_a), len(cfg.lengths_b)
    origin = [0.0, 0.0]
    agent_a = build_member(
        cfg, "a", cfg.lengths_a, cfg.init_a_deg, cfg.lengths_b, cfg.init_b_deg, origin, cfg.base_b, cfg.goal_link_b
    )
    agent_b = build_member(cfg, "b", cfg.lengths_b, cfg.init_b_deg, cfg.lengths_a, cfg.init_a_deg, cfg.base_b, origin, na - 1)
    a_joints, b_joints = list(range(na)), list(range(na + 1, na + 1 + nb))

    def view_a(obs):
        return {
            "joint_angles": obs["joint_angles"][:, :na],
            "joint_velocities": obs["joint_velocities"][:, :na],
            "ends": obs["ends"],
        }

    def view_b(obs):
        ends = torch.cat([obs["ends"][:, na + 1 :], obs["joints"][:, :1], obs["ends"][:, :na]], dim=1)
        sel = slice(na + 1, na + 1 + nb)
        return {
            "joint_angles": obs["joint_angles"][:, sel],
            "joint_velocities": obs["joint_velocities"][:, sel],
            "ends": ends,
        }

    return AgentGroup({"a": (agent_a, view_a, a_joints), "b": (agent_b, view_b, b_joints)}, action_dim=na + 1 + nb)
