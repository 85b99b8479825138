"""Task classes around the IE-arm agent (:mod:`pcaif.bodies.ie_arm`): its config, scene and reach figures."""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import torch

from pcaif import Task
from pcaif.bodies import IEArmSettings, build_ie_arm, ie_integrator
from pcaif.config import IntegratorSettings, TaskConfig
from pcaif.metrics import reach_metrics
from pcaif.plotting import Curve, Panel, ie_arm_scene, panel_figure
from pcaif.rollout import section


@dataclasses.dataclass
class IEArmConfig(TaskConfig, IEArmSettings):
    """The run's settings and the IE arm's (:class:`~pcaif.bodies.IEArmSettings`); the integrator's substeps
    are chosen from the curvature unless set (:func:`~pcaif.bodies.ie_integrator`)."""

    chooses_substeps: ClassVar[bool] = True  #: :func:`~pcaif.bodies.build_ie_arm` resolves ``substeps`` 0

    integrator: IntegratorSettings = dataclasses.field(default_factory=ie_integrator)

    def check(self) -> None:
        TaskConfig.check(self)
        IEArmSettings.check(self)


class IEArmTask(Task):
    """A task with an IE-arm agent: builds it from :meth:`arm_config` (the task's config by default),
    draws its scene, and sizes the drawing to the body's reach."""

    config_cls = IEArmConfig

    def arm_config(self) -> IEArmConfig:
        """The config the agent and plant are built from (a task may add its scene to ``self.cfg``)."""
        return self.cfg

    @property
    def extent(self) -> float:
        body = self.cfg.body.spec()  # the longest path from the base to a link's end
        return 1.05 * float((body.ancestors.double() @ torch.tensor(body.lengths, dtype=torch.float64)).max())

    def model_parts(self, cfg: IEArmConfig) -> dict:
        """Extra pieces of the agent's model, as keyword arguments of :func:`~pcaif.bodies.build_ie_arm`."""
        return {}

    def build(self):
        cfg = self.arm_cfg = self.arm_config()
        agent, plant, self.target_links = build_ie_arm(
            cfg, cfg.integrator, batch_size=cfg.batch_size, seed=cfg.seed, device=cfg.device, **self.model_parts(cfg)
        )
        return agent, plant

    def scene(self, data, t):
        return ie_arm_scene(self.arm_cfg, data, t)


class ReachTargetsTask(IEArmTask):
    """An IE-arm task whose goal is to bring chosen links to targets (while avoiding obstacles):
    per-step link–target distances, :func:`~pcaif.metrics.reach_metrics`, a plot of distances and energies."""

    def distances(self, ends: torch.Tensor, info: dict) -> dict[str, torch.Tensor]:
        """``{"dist_<target>": |link − target|}`` for ``ends (…, L, 2)`` and the plant's object positions."""
        return {
            f"dist_{t['name']}": (ends[..., self.target_links[c], :] - info[t["name"]]).norm(dim=-1)
            for c, t in enumerate(self.arm_cfg.targets)
        }

    def step_metrics(self, t, out, obs, info):
        return self.distances(info["ends"], info)

    def metrics(self, data):
        return reach_metrics(self.arm_cfg, data, self.target_links)

    def plot(self, data, out_dir):
        distances = self.distances(data["info/ends"], section(data, "info"))
        energies = [
            Curve("E extrinsic (IE link)", data["term/extrinsic/prior_x"][:, 0]),
            Curve("E extrinsic dynamics", data["term/extrinsic/dynamics"][:, 0]),
        ]
        panels = [
            Panel(
                "|link − target|",
                [Curve(k.removeprefix("dist_"), d[:, 0]) for k, d in distances.items()],
                hlines=[self.arm_cfg.reach_tolerance],
                log=True,
            ),
            Panel("energy", energies),
        ]
        return [panel_figure(out_dir, f"{self.name}.png", panels, figsize=(7, 5))]
