"""``linear_motion``, ``circular_motion``: build the IE arm with a path attractor, and measure the path error."""

from __future__ import annotations

from pcaif.hierarchy import CircleAttractor, LineAttractor
from pcaif.plotting import Curve, Panel, panel_figure

from .._ie import IEArmTask
from .config import CircularMotionConfig, PathMotionConfig


class PathMotionTask(IEArmTask):
    config_cls = PathMotionConfig

    def model_parts(self, cfg):
        scale, hand = cfg.body.unit_length(), len(cfg.body.spec()) - 1
        speed = cfg.path_speed / (scale * cfg.dt)  # model units per unit time
        if cfg.path == "line":
            attractor = LineAttractor(hand, (cfg.start() / scale).tolist(), cfg.heading().tolist(), speed, cfg.path_gain)
        else:
            attractor = CircleAttractor(
                hand, (cfg.centre() / scale).tolist(), cfg.radius / scale, speed, cfg.path_gain, cfg.clockwise
            )
        return {"paths": [attractor]}

    def step_metrics(self, t, out, obs, info):
        return {"path_error": self.cfg.path_error(info["ends"][:, -1])}

    def metrics(self, data):
        hand = data["info/ends"][:, :, -1].double()  # (T, B, 2)
        err = self.cfg.path_error(hand)
        arm = float(sum(self.cfg.body.spec().lengths))
        return {
            "rms_path_error_rel": float(err.square().mean(0).sqrt().max() / arm),
            "max_path_error": float(err.max()),
            "path_travelled": float(self.cfg.travelled(hand).mean()),
            "path_travelled_target": self.cfg.path_speed * self.cfg.steps,
        }

    def scene(self, data, t):
        out = super().scene(data, t)
        hand = data["info/ends"][: t + 1, 0, -1]
        out["arms"].append((hand, {"color": "tab:orange", "lw": 0.8}))
        return out

    def plot(self, data, out_dir):
        energies = [
            Curve("E extrinsic dynamics", data["term/extrinsic/dynamics"][:, 0]),
            Curve("E extrinsic (IE link)", data["term/extrinsic/prior_x"][:, 0]),
        ]
        panels = [
            Panel("|hand − path|", [Curve("", self.cfg.path_error(data["info/ends"][:, 0, -1].double()))]),
            Panel("energy", energies),
        ]
        return [panel_figure(out_dir, f"{self.name}.png", panels, figsize=(7, 5))]


class LinearMotionTask(PathMotionTask):
    name = "linear_motion"
    summary = "4-DoF IE arm: the hand moves along a straight line (first-order extrinsic attractor, fig:example_circular)"


class CircularMotionTask(PathMotionTask):
    name = "circular_motion"
    summary = "4-DoF IE arm: the hand moves around a circle (first-order extrinsic attractor, fig:example_circular)"
    config_cls = CircularMotionConfig
