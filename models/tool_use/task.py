"""``tool_use``: build the agent and its plant, measure the grasp, the reach and the length belief."""

from __future__ import annotations

import logging

import torch

from pcaif import Task
from pcaif.hierarchy.tools import LENGTH
from pcaif.plotting import Curve, Panel, save_figure
from pcaif.rollout import section

from .config import ToolUseConfig
from .discrete import INTENTIONS
from .model import BALL, SELF, TOOL, VIRTUAL, tool_use_agent
from .world import TOOL as STICK
from .world import tool_use_world

log = logging.getLogger(__name__)

GOAL_TIP_BALL = 15.0  #: the issue's goal: the tip's mean distance from the ball over the last steps below this
GOAL_LENGTH_REL = 0.05  #: and the length belief within this fraction of the stick's length
PATHWAY_COLOURS = {SELF: "tab:cyan", TOOL: "tab:olive", BALL: "salmon"}  #: the believed pathways (light green, light red)


def first_step(flags: torch.Tensor) -> torch.Tensor:
    """``(B,)`` the step (1-based: the plant steps taken) at which ``flags (T, B)`` is first true, −1 if never."""
    first = flags.int().argmax(0) + 1
    return torch.where(flags.any(0), first, torch.full_like(first, -1))


def _median(values: torch.Tensor) -> float:
    """The median of ``values`` (``−1`` for none)."""
    return float(values.float().median()) if values.numel() else -1.0


class ToolUseTask(Task):
    name = "tool_use"
    summary = "4-DoF arm: grasp a drifting stick by its near end, keep its far end on a moving ball (fig:example_tool_use)"
    config_cls = ToolUseConfig

    @property
    def extent(self) -> float:
        return 1.05 * (sum(self.cfg.body.spec().lengths) + self.cfg.tool.length)

    def build(self):
        plant = tool_use_world(self.cfg)
        return tool_use_agent(self.cfg, plant.outcomes), plant

    # ------------------------------------------------------------------ metrics
    def step_metrics(self, t, out, obs, info):
        return {"tip_ball_dist": (info[f"{STICK}_tip"] - info["ball"]).norm(dim=-1), "held": info[f"held_{STICK}"][:, 0]}

    def believed_length(self, data) -> torch.Tensor:
        """``(T, B)`` the tool pathway's belief about the stick's length (plant units)."""
        return data["mu_x/tool_intrinsic"][:, :, 0, VIRTUAL.index(TOOL), LENGTH] * self.cfg.body.unit_length()

    def metrics(self, data):
        info, cfg = section(data, "info"), self.cfg
        held = info[f"held_{STICK}"][..., 0] > 0.5  # (T, B)
        distance = (info[f"{STICK}_tip"] - info["ball"]).norm(dim=-1)  # (T, B)
        grasped_at = first_step(held)
        reached_at = first_step(held & (distance <= cfg.scene.reach_radius))
        last = distance[-min(cfg.scene.last_steps, distance.shape[0]) :].mean(0)
        length_error = (self.believed_length(data)[-1] - cfg.tool.length).abs() / cfg.tool.length
        n = held.shape[1]
        reached = reached_at > 0
        goal = reached & (last < GOAL_TIP_BALL) & (length_error < GOAL_LENGTH_REL)
        out = {
            "seeds": [cfg.seed + k for k in range(n)],
            "tool_grasped": held[-1].tolist(),
            "grasped": int((grasped_at > 0).sum()),
            "reached": int(reached.sum()),
            "steps_to_grasp": grasped_at.tolist(),
            "steps_to_ball": reached_at.tolist(),
            "successes": f"{int(reached.sum())}/{n}",
            "goal_met": f"{int(goal.sum())}/{n}",
            "mean_tip_ball_dist_last500": last.tolist(),
            "tool_length_error_rel": length_error.tolist(),
            "tool_length_belief": self.believed_length(data)[-1].tolist(),
            "median_steps_to_ball": _median(reached_at[reached]),
            "median_tip_ball_dist_last500": float(last.median()),
            "max_tool_length_error_rel": float(length_error.max()),
        }
        log.info(
            "tool_use: grasped %d/%d, tip at the ball %s (tip-ball < %g over the last %d steps and length within %g %%: %s); "
            "steps to grasp %s, to ball %s",
            out["grasped"], n, out["successes"], GOAL_TIP_BALL, cfg.scene.last_steps, 100 * GOAL_LENGTH_REL, out["goal_met"],
            out["steps_to_grasp"], out["steps_to_ball"],
        )  # fmt: skip
        return out

    # ------------------------------------------------------------------ plots
    def plot(self, data, out_dir):
        """The paper's figure (``fig:example_tool_use``): the scene at three moments of the first scene, the tip–ball
        distance and the length belief of every scene, and the discrete phases of the first."""
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib import pyplot as plt

        info, cfg = section(data, "info"), self.cfg
        distance = (info[f"{STICK}_tip"] - info["ball"]).norm(dim=-1)
        lines = {"lw": 0.7}
        panels = [
            Panel("|tip − ball|", [Curve("", distance[:, b], options=lines) for b in range(distance.shape[1])], [cfg.scene.reach_radius], log=True),
            Panel("believed length", [Curve("", self.believed_length(data)[:, b], options=lines) for b in range(distance.shape[1])], [cfg.tool.length]),
        ]  # fmt: skip
        if "categorical/reach" in data:  # the cause of the first scene: the discrete phases
            causes = [Curve(f"v {name}", data["categorical/reach"][:, 0, m]) for m, name in enumerate(INTENTIONS)]
            causes.append(Curve("stick held", info[f"held_{STICK}"][:, 0, 0], ":", options={"color": "k"}))
            panels.append(Panel(f"phases (seed {cfg.seed})", causes))
        fig = plt.figure(figsize=(10, 4 + 2 * len(panels)))
        grid = fig.add_gridspec(1 + len(panels), 3, height_ratios=[2.2] + [1] * len(panels))
        steps = distance.shape[0]
        grasp = int(first_step(info[f"held_{STICK}"][:, :1, 0] > 0.5)[0])
        for k, t in enumerate(
            [grasp - 1 if grasp > 0 else steps // 3, (grasp + steps) // 2 if grasp > 0 else 2 * steps // 3, steps - 1]
        ):
            self._draw(fig.add_subplot(grid[0, k]), self.scene(data, max(t, 0)))
        for k, panel in enumerate(panels):
            self._panel(fig.add_subplot(grid[1 + k, :]), panel)
        return [save_figure(fig, out_dir, f"{self.name}.png")]

    @staticmethod
    def _panel(ax, panel: Panel) -> None:
        for curve in panel.curves:
            ax.plot(curve.values.detach().cpu(), curve.style, label=curve.label, **curve.options)
        for y in panel.hlines:
            ax.axhline(y, color="k", lw=0.6, ls=":")
        ax.set_ylabel(panel.ylabel)
        ax.set_xlabel("step")
        if panel.log:
            ax.set_yscale("log")
        if any(c.label for c in panel.curves):
            ax.legend(loc="best", fontsize=7)

    def _draw(self, ax, scene) -> None:
        for points, style in scene["arms"]:
            ax.plot(points[:, 0], points[:, 1], **style)
        for xy, shape, size, colour in scene["objects"]:
            ax.plot(float(xy[0]), float(xy[1]), "o" if shape == "ball" else "s", color=colour, ms=max(3.0, size / 3))
        reach = self.extent
        ax.set_xlim(-reach, reach)
        ax.set_ylim(-reach, reach)
        ax.set_aspect("equal")
        ax.set_title(scene.get("text", ""), fontsize=8)
        ax.tick_params(labelsize=6)

    def scene(self, data, t):
        """The real arm and stick, the believed self, the tool pathway (light green) and the ball pathway (light red)
        with their virtual levels, and the ball, at step ``t`` of the first scene."""
        scale = self.cfg.body.unit_length()
        arms = [(data["info/joints"][t, 0], {"color": "tab:blue", "lw": 2})]
        stick = torch.stack([data[f"info/{STICK}"][t, 0], data[f"info/{STICK}_tip"][t, 0]])
        arms.append((stick, {"color": "tab:green", "lw": 3}))
        frames = data["mu_x/extrinsic"][t, 0, 0]  # (E, L, 4)
        tips = data["mu_x/tool_extrinsic"][t, 0, 0]  # (E_v, 4)
        for entity, colour in PATHWAY_COLOURS.items():
            points = [torch.zeros(2), *(frames[entity, :, :2] * scale)]
            if entity in VIRTUAL:
                points.append(tips[VIRTUAL.index(entity), :2] * scale)
            arms.append((torch.stack(points), {"color": colour, "linestyle": "--", "lw": 1.0}))
        objects = [(data["info/ball"][t, 0], "ball", self.cfg.scene.ball_radius, "tab:red")]
        held = bool(data[f"info/held_{STICK}"][t, 0, 0] > 0.5)
        return {"arms": arms, "objects": objects, "text": f"t={t}" + (" held" if held else "")}
