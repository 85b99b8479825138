"""``two_agents``: two arms with conflicting goals, each modelling the other in its own frame (``fig:frames_objects``).

Described in ``docs/tasks.md``.
"""

from __future__ import annotations

import dataclasses
import math

import torch

from pcaif import Agent, AgentGroup, ArmWorld, Likelihood, Precision, Sensor, SensorMap, Task
from pcaif.bodies import AttractorSettings, IELinkSettings, ProprioSettings, ie_proprio, proprio_pathway
from pcaif.config import ConfigError
from pcaif.hierarchy import LinkAttractor, PlanarIE, SumDynamics, ie_units
from pcaif.kinematics import BodySpec
from pcaif.plotting import Curve, Panel, panel_figure

from ._common import ArmTaskConfig


@dataclasses.dataclass
class TwoAgentsConfig(ArmTaskConfig):
    """Attributes:
    lengths_a, init_a_deg, lengths_b, init_b_deg: the two chains (b's angles in the world frame).
    base_b: where ``b``'s base is (``a``'s is the origin).
    goal_link_b: the link of ``b`` whose end ``a`` reaches (0: ``b``'s elbow); ``b`` reaches ``a``'s hand.
    proprio, ie, attractor, pi_vision, length_unit: as in the IE arms (:class:`pcaif.bodies.IEArmSettings`);
    ``pi_vision_other`` weighs the observed positions of the other agent's links (and of its base).
    """

    lengths_a: list[float] = dataclasses.field(default_factory=lambda: [50.0, 50.0, 50.0, 40.0, 30.0])
    init_a_deg: list[float] = dataclasses.field(default_factory=lambda: [60.0, 20.0, 20.0, 10.0, 10.0])
    lengths_b: list[float] = dataclasses.field(default_factory=lambda: [100.0, 80.0, 60.0])
    init_b_deg: list[float] = dataclasses.field(default_factory=lambda: [120.0, 20.0, 20.0])
    base_b: list[float] = dataclasses.field(default_factory=lambda: [280.0, 0.0])
    goal_link_b: int = 0
    proprio: ProprioSettings = dataclasses.field(default_factory=ie_proprio)
    ie: IELinkSettings = dataclasses.field(default_factory=IELinkSettings)
    attractor: AttractorSettings = dataclasses.field(default_factory=AttractorSettings)
    pi_vision: float = 0.4
    pi_vision_other: float = 1.0
    length_unit: float = 60.0

    def check(self) -> None:
        super().check()
        self.require_length(len(self.lengths_a), "init_a_deg")
        self.require_length(len(self.lengths_b), "init_b_deg")
        self.require_length(2, "base_b")
        self.require_positive("pi_vision", "pi_vision_other", "length_unit")
        if not 0 <= self.goal_link_b < len(self.lengths_b):
            raise ConfigError(f"goal_link_b: {self.goal_link_b} is not a link of b's {len(self.lengths_b)}-link chain")
        if math.hypot(*self.base_b) == 0:
            raise ConfigError("base_b: the two bases must differ")

    def world(self) -> BodySpec:
        """Both arms in one tree (world frame): a's links, the mount (origin → b's base), b's links."""
        mount = math.degrees(math.atan2(self.base_b[1], self.base_b[0]))
        return BodySpec(
            forest(
                self.lengths_a,
                self.init_a_deg,
                math.hypot(*self.base_b),
                mount,
                self.lengths_b,
                [a - mount for a in self.init_b_deg],
            )
        )


def forest(own, own_deg, mount_length, mount_deg, other, other_deg) -> list[dict]:
    """Links of one agent's model: its chain, a mount link to the other's base, the other's chain on it."""
    n = len(own)
    links = [{"name": f"own{j}", "parent": j - 1, "length": own[j], "init_deg": own_deg[j]} for j in range(n)]
    links.append({"name": "mount", "parent": -1, "length": mount_length, "init_deg": mount_deg})
    links += [{"name": f"other{j}", "parent": n + j, "length": other[j], "init_deg": other_deg[j]} for j in range(len(other))]
    return links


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


class TwoAgentsTask(Task):
    name = "two_agents"
    summary = "5-DoF and 3-DoF IE arms with conflicting goals, each modelling the other (fig:frames_objects)"
    config_cls = TwoAgentsConfig

    @property
    def extent(self) -> float:
        cfg = self.cfg
        return 1.05 * max(sum(cfg.lengths_a), sum(cfg.lengths_b) + math.hypot(*cfg.base_b)) * 0.75

    def build(self):
        cfg = self.cfg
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

        group = AgentGroup({"a": (agent_a, view_a, a_joints), "b": (agent_b, view_b, b_joints)}, action_dim=na + 1 + nb)
        plant = ArmWorld.from_body(cfg.world(), dt=cfg.dt, batch_size=cfg.batch_size, device=cfg.device)
        return group, plant

    def _distances(self, ends: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        na = len(self.cfg.lengths_a)
        hand_a, hand_b, goal_a = ends[..., na - 1, :], ends[..., -1, :], ends[..., na + 1 + self.cfg.goal_link_b, :]
        return (hand_a - goal_a).norm(dim=-1), (hand_b - hand_a).norm(dim=-1)

    def step_metrics(self, t, out, obs, info):
        dist_a, dist_b = self._distances(info["ends"])
        return {"dist_a": dist_a, "dist_b": dist_b}

    def other_belief_error(self, data, prefix: str, n_own: int, real: torch.Tensor) -> float:
        """Mean over the run of the distance between agent ``prefix``'s belief of the other's link ends (after its
        ``n_own`` links and the mount) and the real ones ``real (T, B, L_other, 2)``."""
        belief = data[f"mu_x/{prefix}_extrinsic"][:, :, 0, 0, n_own + 1 :, :2] * self.cfg.length_unit
        return float((belief - real).norm(dim=-1).mean())

    def metrics(self, data):
        ends, na, nb = data["info/ends"], len(self.cfg.lengths_a), len(self.cfg.lengths_b)
        dist_a, dist_b = self._distances(ends)  # (T, B)
        return {
            "belief_of_other_error_a": self.other_belief_error(data, "a", na, ends[:, :, na + 1 :]),
            "belief_of_other_error_b": self.other_belief_error(data, "b", nb, ends[:, :, :na]),
            "min_dist_a": float(dist_a.min(0).values.mean()),
            "min_dist_b": float(dist_b.min(0).values.mean()),
            "final_dist_a": float(dist_a[-1].mean()),
            "final_dist_b": float(dist_b[-1].mean()),
            **self.retraction(ends),
        }

    def retraction(self, ends: torch.Tensor) -> dict:
        """How far ``b`` first stretches out and then pulls back (``fig:frames_objects``: "the second agent
        gradually retracts"): its hand's distance from its base, at the most and at the end, and the step
        of the most. ``retraction_b = 1 − final / most``."""
        reach = (ends[:, :, -1] - torch.as_tensor(self.cfg.base_b).to(ends)).norm(dim=-1)  # (T, B)
        most, step = reach.max(0)
        return {
            "reach_b_max": float(most.mean()),
            "reach_b_max_step": int(step[0]),
            "reach_b_final": float(reach[-1].mean()),
            "retraction_b": float((1 - reach[-1] / most).mean()),
        }

    def scene(self, data, t):
        na = len(self.cfg.lengths_a)
        joints = data["info/joints"][t, 0]
        parents = torch.tensor(self.cfg.world().parents) + 1
        arms = []
        for j, p in enumerate(parents.tolist()):
            if j == na:
                continue  # the mount is not a body part
            colour = "tab:red" if j < na else "tab:blue"
            arms.append((torch.stack([joints[p], joints[j + 1]]), {"color": colour, "lw": 2}))
        return {"arms": arms, "objects": [], "text": f"t={t}"}

    def plot(self, data, out_dir):
        dist_a, dist_b = self._distances(data["info/ends"][:, 0])
        panel = Panel("distance", [Curve("a: |hand − b's elbow|", dist_a), Curve("b: |hand − a's hand|", dist_b)])
        return [panel_figure(out_dir, "two_agents.png", [panel], figsize=(7, 3.5))]


__all__ = ["AgentGroup", "TwoAgentsConfig", "TwoAgentsTask", "build_member", "forest"]
