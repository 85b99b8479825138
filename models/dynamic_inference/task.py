"""``dynamic_inference``: build the hybrid agent and its driven plant, and score the inferred object per window."""

from __future__ import annotations

import torch

from pcaif import SensorMap, Task
from pcaif.bodies.arm import ReachSensor
from pcaif.hybrid import CategoricalCause, HybridAgent
from pcaif.plotting import Curve, Panel, joint_arm_scene, panel_figure
from pcaif.rollout import section

from .config import OBJECT_SIZE, OBJECTS, DynamicInferenceConfig
from .model import hybrid_arm
from .world import driven_arm


class DynamicInferenceTask(Task):
    name = "dynamic_inference"
    summary = "1-DoF arm: infer which of two moving objects it follows, by model reduction (fig:example_inference)"
    config_cls = DynamicInferenceConfig

    @property
    def extent(self) -> float:
        return 2.0 * self.cfg.length

    def build(self):
        cfg = self.cfg
        arm, hybrid, proprio_sensor = hybrid_arm(cfg)
        cause = CategoricalCause(
            "target", len(OBJECTS), window=cfg.window, prior=torch.tensor(cfg.prior), batch_size=cfg.batch_size
        )
        # an object beyond the arm's reach is seen at the edge of it, in its direction: what the 1-DoF arm can follow
        vision = ReachSensor(["hand", *OBJECTS], "arm", "vision", scale=1 / cfg.length, stack=True, reach=1.0)
        sensors = [proprio_sensor, vision]
        agent = HybridAgent([arm], hybrids=[hybrid], causes=[cause], dt=cfg.dt, sensors=SensorMap(sensors))
        return agent, driven_arm(cfg)

    # ------------------------------------------------------------------ metrics
    def windows(self, data) -> dict[str, torch.Tensor]:
        """Per scored window (after the first): ``probs`` ``(W, B, M)`` at its end, ``truth`` ``(W, B)``, ``mixed`` ``(W, B)``."""
        t_len = self.cfg.window
        count = data["mu_v/arm"].shape[0] // t_len
        probs = data["mu_v/arm"][t_len - 1 :: t_len][:count, :, 0]  # (count, B, M): v after each comparison
        followed = data["info/followed"][..., 0].long()  # (T, B), plant step t
        seen = torch.cat([followed[:1], followed[:-1]])  # the motion observed at agent step t
        batch, models = followed.shape[1], len(OBJECTS)
        votes = torch.nn.functional.one_hot(seen[: count * t_len], models).reshape(count, t_len, batch, models).sum(1)
        return {"probs": probs[1:], "truth": votes.argmax(-1)[1:], "mixed": (votes.max(-1).values < t_len)[1:]}

    def metrics(self, data):
        w = self.windows(data)
        if w["truth"].numel() == 0:
            return {"accuracy": None, "windows": 0, "accuracy_unmixed": None, "mean_confidence": None}  # too short to score
        correct = (w["probs"].argmax(-1) == w["truth"]).float()  # (W, B)
        unmixed = ~w["mixed"]
        return {
            "accuracy": float(correct.mean()),
            "windows": int(correct.shape[0]),
            "accuracy_unmixed": float(correct[unmixed].mean()) if unmixed.any() else None,
            "mean_confidence": float(w["probs"].gather(-1, w["truth"].unsqueeze(-1)).mean()),
        }

    def step_metrics(self, t, out, obs, info):
        return {"followed": info["followed"][:, 0]}

    # ------------------------------------------------------------------ plots
    def plot(self, data, out_dir):
        info, deg, causes = section(data, "info"), torch.rad2deg, data["mu_v/arm"][:, 0, 0]  # causes (T, M)
        angles = [Curve("θ (hand)", deg(info["joint_angles"][:, 0, 0]))]
        for m, name in enumerate(OBJECTS):
            angles += [
                Curve(f"φ {name}", deg(torch.atan2(info[name][:, 0, 1], info[name][:, 0, 0]))),
                Curve(f"μ {name}", deg(data["mu_x/arm"][:, 0, 0, m + 1, 0]), ":"),
            ]
        w = self.windows(data)
        ends = [(i + 2) * self.cfg.window - 1 for i in range(w["probs"].shape[0])]
        windows = [
            Curve(f"v {name} at window end", w["probs"][:, 0, m], "o-", x=ends, options={"ms": 3})
            for m, name in enumerate(OBJECTS)
        ]
        panels = [
            Panel("angle (deg)", angles),
            Panel(
                "hidden causes",
                [Curve(f"v {name}", causes[:, m]) for m, name in enumerate(OBJECTS)]
                + [Curve("followed (0 ball, 1 square)", info["followed"][:, 0, 0], "k:", options={"lw": 0.8})],
            ),
            Panel("per window", windows + [Curve("true object", w["truth"][:, 0], "kx", x=ends)]),
        ]
        return [panel_figure(out_dir, "dynamic_inference.png", panels, figsize=(7, 8))]

    def scene(self, data, t):
        size = OBJECT_SIZE
        objects = [(data["info/ball"][t, 0], "ball", size, "tab:red"), (data["info/square"][t, 0], "square", size, "tab:gray")]
        v = data["mu_v/arm"][t, 0, 0]
        return joint_arm_scene(
            data, t, [self.cfg.length], entities=3, objects=objects, text=f"t={t} v=({float(v[0]):.2f}, {float(v[1]):.2f})"
        )
