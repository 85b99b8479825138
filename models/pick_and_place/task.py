"""``pick_and_place``: build the agent and its plant, and measure the picks and the placements."""

from __future__ import annotations

import logging

import torch

from pcaif import Task
from pcaif.kinematics import tree_forward_kinematics
from pcaif.plotting import Curve, Panel, panel_figure, save_figure, subplots
from pcaif.rollout import section

from .config import ARM, PickAndPlaceConfig
from .discrete import GRIPS, INTENTIONS
from .model import BALL, SELF, pick_and_place_agent
from .world import PLACED, pick_and_place_world

log = logging.getLogger(__name__)


def first_step(flags: torch.Tensor) -> torch.Tensor:
    """``(B,)`` the step (1-based: the plant steps taken) at which ``flags (T, B)`` is first true, −1 if never."""
    first = flags.int().argmax(0) + 1
    return torch.where(flags.any(0), first, torch.full_like(first, -1))


class PickAndPlaceTask(Task):
    name = "pick_and_place"
    summary = "4-DoF arm and two-finger hand: pick a ball bouncing in a box, carry it, place it at a goal (fig:example_grasping)"
    config_cls = PickAndPlaceConfig

    @property
    def extent(self) -> float:
        xmin, ymin, xmax, ymax = self.cfg.scene.box
        return max(abs(xmin), abs(xmax), abs(ymin), abs(ymax))

    def build(self):
        plant = pick_and_place_world(self.cfg)
        return pick_and_place_agent(self.cfg, plant.outcomes), plant

    # ------------------------------------------------------------------ metrics
    def hand_ball_distance(self, info: dict) -> torch.Tensor:
        return (info["grasp"] - info["ball"]).norm(dim=-1)  # (T, B)

    def step_metrics(self, t, out, obs, info):
        return {
            "hand_ball_dist": (info["grasp"] - info["ball"]).norm(dim=-1),
            "ball_goal_dist": (info["ball"] - info["goal"]).norm(dim=-1),
            "held": info["held_ball"][:, 0],
        }

    def reach(self) -> float:
        """How far from the base the hand can hold the ball: the arm's length to the wrist's end plus the grasp radius."""
        return sum(link.length for link in self.cfg.body.spec().links[: len(ARM)]) + self.cfg.grasp.radius

    def metrics(self, data):
        info = section(data, "info")
        held = info["held_ball"][..., 0] > 0.5  # (T, B)
        placed = info["ball_state"][..., 0] == PLACED
        picked_at, placed_at = first_step(held), first_step(placed)
        released = held[:-1] & ~held[1:]  # (T - 1, B): the grip opened on the ball
        drops = (released & ~placed[1:]).sum(0)
        distance = self.hand_ball_distance(info)
        before = torch.arange(held.shape[0]).unsqueeze(1) < torch.where(picked_at > 0, picked_at - 1, held.shape[0])
        in_reach = first_step(info["ball"].norm(dim=-1) <= self.reach())
        n = held.shape[1]
        picks, places = picked_at[picked_at > 0].float(), placed_at[placed_at > 0].float()
        out = {
            "seeds": [self.cfg.seed + k for k in range(n)],
            "picked": int((picked_at > 0).sum()),
            "placed": int((placed_at > 0).sum()),
            "successes": f"{int((placed_at > 0).sum())}/{n}",
            "steps_to_pick": picked_at.tolist(),
            "steps_to_place": placed_at.tolist(),
            "median_steps_to_pick": float(picks.quantile(0.5)) if len(picks) else -1.0,
            "median_steps_to_place": float(places.quantile(0.5)) if len(places) else -1.0,
            "drops": drops.tolist(),
            "min_hand_ball_dist": torch.where(before, distance, torch.inf).min(0).values.tolist(),
            "first_in_reach": in_reach.tolist(),
        }
        log.info(
            "pick_and_place: picked %d/%d, placed %d/%d; steps to pick %s, to place %s",
            out["picked"], n, out["placed"], n, out["steps_to_pick"], out["steps_to_place"],
        )  # fmt: skip
        return out

    # ------------------------------------------------------------------ plots
    def plot(self, data, out_dir):
        info, cfg = section(data, "info"), self.cfg
        distance = self.hand_ball_distance(info)
        to_goal = (info["ball"] - info["goal"]).norm(dim=-1)
        lines = {"lw": 0.7}
        panels = [
            Panel("|hand − ball|", [Curve("", distance[:, b], options=lines) for b in range(distance.shape[1])], [cfg.grasp.radius], log=True),
            Panel("|ball − goal|", [Curve("", to_goal[:, b], options=lines) for b in range(to_goal.shape[1])], [cfg.scene.place_radius], log=True),
        ]  # fmt: skip
        if "categorical/reach" in data:  # the causes of the first scene: the discrete phases
            causes = [Curve(f"v {name}", data["categorical/reach"][:, 0, m]) for m, name in enumerate(INTENTIONS)]
            causes += [Curve(f"v {name}", data["categorical/grip"][:, 0, m], "--") for m, name in enumerate(GRIPS)]
            causes.append(Curve("ball held", info["held_ball"][:, 0, 0], ":", options={"color": "k"}))
            panels.append(Panel(f"phases (seed {cfg.seed})", causes))
        files = [panel_figure(out_dir, f"{self.name}.png", panels, figsize=(7, 8))]
        return files + [self.plot_paths(data, out_dir)]

    def plot_paths(self, data, out_dir):
        """The hand's and the ball's paths in the box for the first scene, with the goal."""
        info, cfg = section(data, "info"), self.cfg
        fig, ax = subplots(1, figsize=(7, 4.6))
        hand, ball = info["grasp"][:, 0], info["ball"][:, 0]
        ax.plot(ball[:, 0], ball[:, 1], color="tab:red", lw=0.7, label="ball")
        ax.plot(hand[:, 0], hand[:, 1], color="tab:blue", lw=0.9, label="hand")
        ax.plot(*cfg.scene.goal, "k*", ms=10, label="goal")
        xmin, ymin, xmax, ymax = cfg.scene.box
        ax.plot([xmin, xmax, xmax, xmin, xmin], [ymin, ymin, ymax, ymax, ymin], color="tab:gray", lw=0.6)
        ax.set_aspect("equal")
        ax.legend(loc="best", fontsize=7)
        ax.set_xlabel("x")
        return save_figure(fig, out_dir, f"{self.name}_paths.png")

    def scene(self, data, t):
        """The real arm and hand, the believed self and the believed posture that would hold the ball, ball and goal."""
        body = self.cfg.body.spec()
        parents = [p + 1 for p in body.parents]
        lengths, ancestors = torch.tensor(body.lengths), body.ancestors

        def segments(points, style):
            return [(torch.stack([points[p], points[j + 1]]), style) for j, p in enumerate(parents)]

        arms = segments(data["info/joints"][t, 0], {"color": "tab:blue", "lw": 2})
        for entity, colour in ((SELF, "tab:cyan"), (BALL, "tab:red")):
            angles = data["mu_x/intrinsic"][t, 0, 0, entity].to(lengths)
            ends = tree_forward_kinematics(angles, lengths, ancestors)[1]  # (L, 2)
            arms += segments(torch.cat([torch.zeros(1, 2), ends]), {"color": colour, "linestyle": "--", "lw": 0.8})
        held = bool(data["info/held_ball"][t, 0, 0] > 0.5)
        objects = [
            (torch.tensor(self.cfg.scene.goal), "square", self.cfg.scene.place_radius, "tab:green"),
            (data["info/ball"][t, 0], "ball", self.cfg.scene.ball_radius, "tab:gray" if held else "tab:orange"),
        ]
        return {"arms": arms, "objects": objects, "text": f"t={t}" + (" held" if held else "")}
