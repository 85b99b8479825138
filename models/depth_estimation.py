"""``depth_estimation``: two eyes verge on a target and infer its depth (``fig:example_camera``, Priorelli 2023c).

Described in ``docs/tasks.md``.
"""

from __future__ import annotations

import dataclasses
import math

import torch

from pcaif import Agent, Likelihood, Precision, Sensor, SensorMap, Task, Unit
from pcaif.bodies import proprio_noise, proprio_pathway
from pcaif.bodies.eyes import COORDINATES, Fixation, TargetImages, cause_of, head_point
from pcaif.config import ConfigError
from pcaif.hierarchy import PerspectiveProjection
from pcaif.metrics import first_step_within
from pcaif.plants.eyes import BinocularEyes
from pcaif.plotting import save_figure

from ._common import ArmTaskConfig


@dataclasses.dataclass
class DepthEstimationConfig(ArmTaskConfig):
    """Attributes:
    baseline: distance between the eyes (plant units); the eyes are at ``(∓baseline/2, 0)``.
    focal_length: ``f`` of both eyes' pinholes (image units).
    init_deg: initial gaze angles (left, right; 0 = straight ahead, positive toward ``+x``).
    limit_deg: the eyes turn within ``±limit_deg``.
    targets: ``[x, depth]`` of the target (one for every batch element, or one each); empty: drawn at
        random, one per batch element, from a generator seeded by ``seed``: depth uniform in
        ``depth_range``, direction from the head's centre uniform within ``±azimuth_deg``.
    belief_init: initial belief over the target ``[x, depth]`` (plant units).
    target_coordinates: the cause holds ``(x, depth)`` (``depth``) or ``(x, 1/depth)`` (``inverse_depth``).
    length_unit: plant units per model unit.
    pi_image: ``Π`` of the projected images (normalised image coordinates).
    pi_dynamics, fixation_gain: ``Πₓ`` and ``k`` of the fixation attractor.
    cause_rate: rate of the target belief's update.
    min_depth: the model clamps a believed point's depth in an eye's frame at this (plant units).
    noise_image: std of the image noise (image units).
    tolerance_rel: relative depth error of ``steps_to_converge``.
    """

    baseline: float = 80.0
    focal_length: float = 10.0
    init_deg: list[float] = dataclasses.field(default_factory=lambda: [0.0, 0.0])
    limit_deg: float = 60.0
    targets: list[list[float]] = dataclasses.field(default_factory=list)
    depth_range: list[float] = dataclasses.field(default_factory=lambda: [50.0, 250.0])
    azimuth_deg: float = 25.0
    belief_init: list[float] = dataclasses.field(default_factory=lambda: [0.0, 150.0])
    target_coordinates: str = "inverse_depth"
    length_unit: float = 100.0
    pi_image: float = 1.0
    pi_dynamics: float = 1.0
    fixation_gain: float = 0.5
    cause_rate: float = 1.0
    min_depth: float = 5.0
    noise_image: float = 0.0
    tolerance_rel: float = 0.02

    def check(self) -> None:
        super().check()
        self.require_positive("baseline", "focal_length", "length_unit", "pi_image", "pi_dynamics", "fixation_gain")
        self.require_positive("cause_rate", "min_depth", "tolerance_rel")
        self.require_length(2, "init_deg", "belief_init", "depth_range")
        if self.target_coordinates not in COORDINATES:
            raise ConfigError(f"target_coordinates must be one of {COORDINATES}, got {self.target_coordinates!r}")
        if not 0 < self.limit_deg < 90:
            raise ConfigError(f"limit_deg must be in (0, 90), got {self.limit_deg}")
        if any(abs(a) > self.limit_deg for a in self.init_deg):
            raise ConfigError(f"init_deg: {self.init_deg} outside ±limit_deg = ±{self.limit_deg}")
        if not 0 < self.depth_range[0] <= self.depth_range[1]:
            raise ConfigError(f"depth_range must be [min, max] with 0 < min <= max, got {self.depth_range}")
        if not 0 <= self.azimuth_deg < 90:
            raise ConfigError(f"azimuth_deg must be in [0, 90), got {self.azimuth_deg}")
        if self.noise_image < 0:
            raise ConfigError(f"noise_image must be >= 0, got {self.noise_image}")
        if self.belief_init[1] <= 0:
            raise ConfigError(f"belief_init: the believed depth must be > 0 (in front of the eyes), got {self.belief_init}")
        if self.targets and len(self.targets) not in (1, self.batch_size):
            raise ConfigError(f"targets: give 1 or batch_size={self.batch_size} targets, got {len(self.targets)}")
        for i, target in enumerate(self.targets):
            self._check_target(i, target)

    def _check_target(self, i: int, target: list[float]) -> None:
        if len(target) != 2:
            raise ConfigError(f"targets[{i}]: expected [x, depth], got {target}")
        if target[1] <= 0:
            raise ConfigError(f"targets[{i}]: depth {target[1]} is not in front of the eyes (must be > 0)")
        angles = torch.deg2rad(torch.tensor(self.init_deg, dtype=torch.float64))
        eyes = PerspectiveProjection(self.eye_positions(), self.focal_length)
        if (eyes.eye_frames(angles, torch.tensor(target, dtype=torch.float64))[:, 1] <= 0).any():
            raise ConfigError(f"targets[{i}]: {target} is behind an eye at the initial gaze init_deg={self.init_deg}")

    def eye_positions(self) -> list[float]:
        """Lateral positions of the eyes on the baseline ``y = 0``."""
        return [-self.baseline / 2, self.baseline / 2]


def draw_targets(cfg: DepthEstimationConfig) -> torch.Tensor:
    """``(B, 2)`` targets: the configured ones, or random ones from a generator seeded by ``cfg.seed``."""
    if cfg.targets:
        return torch.tensor(cfg.targets, dtype=torch.float64).expand(cfg.batch_size, 2).clone()
    gen = torch.Generator().manual_seed(cfg.seed)
    u = torch.rand((cfg.batch_size, 2), generator=gen, dtype=torch.float64)
    lo, hi = cfg.depth_range
    depth = lo + u[:, 0] * (hi - lo)
    azimuth = math.radians(cfg.azimuth_deg) * (2 * u[:, 1] - 1)
    return torch.stack([depth * torch.tan(azimuth), depth], dim=-1)


def build_agent(cfg: DepthEstimationConfig) -> Agent:
    """The ``eyes`` unit (gaze angles; the target as the hidden cause), its sensors and reflex arc."""
    scale, coords = cfg.length_unit, cfg.target_coordinates
    model = PerspectiveProjection([e / scale for e in cfg.eye_positions()], 1.0, min_depth=cfg.min_depth / scale)
    proprio, proprio_sensor, action_map = proprio_pathway(cfg.proprio, cfg.dt, "eyes", model.num_eyes)
    image = Likelihood(TargetImages(model, coords), Precision(cfg.pi_image, name="eyes/image"))
    unit = Unit(
        "eyes",
        (model.num_eyes,),
        orders=2,
        init_state=torch.deg2rad(torch.tensor(cfg.init_deg)),
        dynamics=Fixation(model, cfg.fixation_gain, coords),
        dynamics_precision=Precision(cfg.pi_dynamics, name="eyes/dynamics"),
        likelihoods={"proprio": proprio, "image": image},
        cause_shape=(2,),
        cause_rate=cfg.cause_rate,
        init_cause=cause_of(torch.tensor(cfg.belief_init) / scale, coords),
        batch_size=cfg.batch_size,
    )
    sensors = SensorMap([proprio_sensor, Sensor("image", "eyes", "image", scale=1 / cfg.focal_length)])
    return Agent([unit], dt=cfg.dt, sensors=sensors, action_map=action_map, dt_action=cfg.proprio.dt_action)


class DepthEstimationTask(Task):
    name = "depth_estimation"
    summary = "two eyes fixate a target and infer its depth from their projections (fig:example_camera)"
    config_cls = DepthEstimationConfig

    @property
    def extent(self) -> float:
        return 1.1 * max([self.cfg.depth_range[1]] + [t[1] for t in self.cfg.targets])

    def build(self):
        cfg = self.cfg
        noise = proprio_noise(cfg.proprio)
        if cfg.noise_image > 0:
            noise["image"] = cfg.noise_image
        self.projection = PerspectiveProjection(cfg.eye_positions(), cfg.focal_length)
        plant = BinocularEyes(
            self.projection, draw_targets(cfg), cfg.init_deg, limit_deg=cfg.limit_deg, dt=cfg.dt, noise=noise, device=cfg.device
        )
        self.agent = build_agent(cfg)
        return self.agent, plant

    def believed(self, mu_v: torch.Tensor) -> torch.Tensor:
        """The believed target in plant units ``(…, 2)`` from cause beliefs ``(…, 1, 2)``."""
        return head_point(mu_v[..., 0, :], self.cfg.target_coordinates) * self.cfg.length_unit

    def errors(self, target, believed, angles) -> dict[str, torch.Tensor]:
        """Relative depth error ``(…,)`` and the worst eye's fixation error ``(…,)`` (degrees)."""
        depth_rel = (believed[..., 1] - target[..., 1]).abs() / target[..., 1]
        off = torch.rad2deg(self.projection.fixation_angles(target.to(angles)) - angles).abs().amax(-1)
        return {"depth_error_rel": depth_rel, "fixation_error_deg": off}

    def step_metrics(self, t, out, obs, info):
        return self.errors(info["target"], self.believed(self.agent.units["eyes"].mu_v), info["joint_angles"])

    def metrics(self, data):
        target, angles = data["info/target"], data["info/joint_angles"]  # (T, B, 2), (T, B, N)
        believed = self.believed(data["mu_v/eyes"])  # (T, B, 2)
        err = self.errors(target, believed, angles)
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
        believed = self.believed(data["mu_v/eyes"])
        fig, ax = plt.subplots(1, 3, figsize=(14, 4.2))
        self._draw_top_view(ax[0], data, len(angles) - 1)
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
        rel = self.errors(target, believed, angles)["depth_error_rel"]  # (T, B)
        ax[2].plot(rel.clamp_min(1e-6), lw=0.7)
        ax[2].axhline(self.cfg.tolerance_rel, color="k", lw=0.6, ls=":")
        ax[2].set_yscale("log")
        ax[2].set_xlabel("step")
        ax[2].set_ylabel("|depth error| / depth (every element)")
        return [save_figure(fig, out_dir, "depth_estimation.png")]

    def _draw_top_view(self, ax, data, t):
        scene = self.scene(data, t)
        for line, style in scene["arms"]:
            ax.plot(line[:, 0], line[:, 1], **style)
        for xy, _, size, colour in scene["objects"]:
            ax.plot(xy[0], xy[1], "o", color=colour, markersize=size / 2)
        reach = self.extent
        ax.set_xlim(-0.6 * reach, 0.6 * reach)
        ax.set_ylim(-0.05 * reach, 1.05 * reach)
        ax.set_aspect("equal")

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
                (self.believed(data["mu_v/eyes"][t, 0]), "ball", 6.0, "tab:orange"),
            ],
            "text": f"t={t}",
        }
