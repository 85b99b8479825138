"""``depth_estimation``: build the eyes and their plant, and measure the inferred depth and the vergence."""

from __future__ import annotations

import torch

from pcaif import Task
from pcaif.hierarchy import PerspectiveProjection
from pcaif.metrics import first_step_within
from pcaif.plotting import save_figure

from .config import DepthEstimationConfig
from .model import believed_target, build_agent
from .world import draw_top_view, estimation_errors, eyes_world


class DepthEstimationTask(Task):
    name = "depth_estimation"
    summary = "two eyes fixate a target and infer its depth from their projections (fig:example_camera)"
    config_cls = DepthEstimationConfig

    @property
    def extent(self) -> float:
        return 1.1 * max([self.cfg.depth_range[1]] + [t[1] for t in self.cfg.targets])

    def build(self):
        self.projection = PerspectiveProjection(self.cfg.eye_positions(), self.cfg.focal_length)
        plant = eyes_world(self.cfg, self.projection)
        self.agent = build_agent(self.cfg)
        return self.agent, plant

    def step_metrics(self, t, out, obs, info):
        return estimation_errors(
            self.projection, info["target"], believed_target(self.cfg, self.agent.units["eyes"].mu_v), info["joint_angles"]
        )

    def metrics(self, data):
        target, angles = data["info/target"], data["info/joint_angles"]  # (T, B, 2), (T, B, N)
        believed = believed_target(self.cfg, data["mu_v/eyes"])  # (T, B, 2)
        err = estimation_errors(self.projection, target, believed, angles)
        first = first_step_within(err["depth_error_rel"], self.cfg.tolerance_rel)
        vergence = self.projection.fixation_point(angles[-1])  # (B, 2): where the real gaze lines cross
        return {
            "depth_error_rel": float(err["depth_error_rel"][-1].max()),
            "depth_error_rel_mean": float(err["depth_error_rel"][-1].mean()),
            "position_error": float((believed[-1] - target[-1]).norm(dim=-1).max()),
            "fixation_error_deg": float(err["fixation_error_deg"][-1].max()),
            "vergence_depth_error_rel": float(((vergence[:, 1] - target[-1, :, 1]).abs() / target[-1, :, 1]).max()),
            "steps_to_converge": int(first.max()) if (first >= 0).all() else -1,
            "target_depths": [float(d) for d in target[-1, :, 1]],
        }

    def plot(self, data, out_dir):
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        target, angles, image = data["info/target"], data["info/joint_angles"], data["info/image"]
        believed = believed_target(self.cfg, data["mu_v/eyes"])
        fig, ax = plt.subplots(1, 3, figsize=(14, 4.2))
        draw_top_view(ax[0], self.scene(data, len(angles) - 1), self.extent)
        ax[0].plot(believed[:, 0, 0], believed[:, 0, 1], color="tab:orange", lw=0.8, label="belief")
        fixation = self.projection.fixation_point(angles[:, 0])
        ax[0].plot(fixation[:, 0], fixation[:, 1], color="tab:blue", lw=0.8, label="fixation point")
        ax[0].legend(fontsize=7, loc="lower right")
        ax[0].set_title("top view (batch element 0)", fontsize=9)
        seen = PerspectiveProjection(self.cfg.eye_positions(), self.cfg.focal_length, min_depth=self.cfg.min_depth)
        predicted = seen(angles[:, 0], believed[:, 0].to(angles))  # (T, N): the belief as the real eyes would see it
        for i, (name, colour) in enumerate([("left", "tab:blue"), ("right", "tab:green")]):
            ax[1].plot(image[:, 0, i], color=colour, label=f"{name} eye: target")
            ax[1].plot(predicted[:, i], color=colour, ls="--", lw=0.8, label=f"{name} eye: belief")
        ax[1].set_xlabel("step")
        ax[1].set_ylabel("image coordinate")
        ax[1].legend(fontsize=7)
        rel = estimation_errors(self.projection, target, believed, angles)["depth_error_rel"]  # (T, B)
        ax[2].plot(rel.clamp_min(1e-6), lw=0.7)
        ax[2].axhline(self.cfg.tolerance_rel, color="k", lw=0.6, ls=":")
        ax[2].set_yscale("log")
        ax[2].set_xlabel("step")
        ax[2].set_ylabel("|depth error| / depth (every element)")
        return [save_figure(fig, out_dir, "depth_estimation.png")]

    def scene(self, data, t):
        eyes = self.projection.eyes
        angles = data["info/joint_angles"][t, 0]
        reach = self.extent
        gaze = [
            torch.stack([e, e + reach * torch.stack([torch.sin(a), torch.cos(a)])]) for e, a in zip(eyes, angles, strict=True)
        ]
        return {
            "arms": [(g, {"color": "tab:blue", "lw": 1.0}) for g in gaze],
            "objects": [(e, "ball", 6.0, "tab:blue") for e in eyes]
            + [
                (data["info/target"][t, 0], "ball", 8.0, "tab:red"),
                (believed_target(self.cfg, data["mu_v/eyes"][t, 0]), "ball", 6.0, "tab:orange"),
            ],
            "text": f"t={t}",
        }
