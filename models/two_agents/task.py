"""``two_agents``: build the two agents and their shared plant, and measure how close each hand comes to its goal."""

from __future__ import annotations

import math

import torch

from pcaif import ArmWorld, Task
from pcaif.plotting import Curve, Panel, panel_figure

from .config import TwoAgentsConfig
from .model import agent_group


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
        group = agent_group(cfg)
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
