"""``keep_orientation``: a 4-DoF IE arm reaches a ball while its hand keeps its initial orientation

Described in ``docs/tasks.md``.
"""

from __future__ import annotations

import dataclasses

import torch

from pcaif import Precision, Prior
from pcaif.hierarchy import OrientationHold
from pcaif.plotting import Curve, Panel, panel_figure

from ._ie import IEArmConfig, ReachTargetsTask


@dataclasses.dataclass
class KeepOrientationConfig(IEArmConfig):
    """Attributes:
    pi_hold, pi_hold_vel: precisions of the hand orientation's prior and of its velocity's (zero).
    """

    pi_hold: float = 1.0
    pi_hold_vel: float = 1.0

    def check(self) -> None:
        super().check()
        self.require_positive("pi_hold", "pi_hold_vel")

    def hand_orientation(self) -> float:
        """The hand's initial absolute orientation (radians): the sum of its chain's initial angles."""
        body = self.body.spec()
        return float(body.ancestors[-1].double() @ torch.deg2rad(torch.tensor(body.init_deg, dtype=torch.float64)))


def hand_orientation_error_deg(data: dict, target: float) -> torch.Tensor:
    """``(T, B)`` |real hand orientation − target| in degrees (the last segment's direction in the plant)."""
    seg = data["info/ends"][:, :, -1] - data["info/joints"][:, :, -2]
    err = torch.atan2(seg[..., 1], seg[..., 0]) - target
    return torch.rad2deg(torch.atan2(torch.sin(err), torch.cos(err))).abs()


class KeepOrientationTask(ReachTargetsTask):
    name = "keep_orientation"
    summary = "4-DoF IE arm: reach a ball while the hand keeps its orientation (fig:example_maintain)"
    config_cls = KeepOrientationConfig

    def model_parts(self, cfg):
        links = len(cfg.body.spec())
        hold = OrientationHold(cfg.body.spec().ancestors, [links - 1], [cfg.hand_orientation()])
        pi = torch.tensor([cfg.pi_hold, cfg.pi_hold_vel]).view(2, 1, 1)
        return {"intrinsic_prior": Prior(Precision(pi, name="intrinsic/hold"), mean=hold)}

    def metrics(self, data):
        out = super().metrics(data)
        err = hand_orientation_error_deg(data, self.cfg.hand_orientation())
        out["max_orientation_error_deg"] = float(err.max())
        out["final_orientation_error_deg"] = float(err[-1].max())
        return out

    def plot(self, data, out_dir):
        error = hand_orientation_error_deg(data, self.cfg.hand_orientation())[:, 0]
        panel = Panel("|hand orientation error| (deg)", [Curve("", error)])
        return super().plot(data, out_dir) + [panel_figure(out_dir, "keep_orientation_angle.png", [panel], figsize=(7, 3))]


__all__ = ["KeepOrientationConfig", "KeepOrientationTask", "hand_orientation_error_deg"]
