"""The generative process of ``depth_estimation``: two eyes on a baseline and a static target, drawn or configured.

Also the errors of the belief and of the gaze against it (what the metrics measure) and the plot's top view.
"""

from __future__ import annotations

import math

import torch

from pcaif.bodies import plant_noise
from pcaif.hierarchy import PerspectiveProjection
from pcaif.plants.eyes import BinocularEyes

from .config import DepthEstimationConfig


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


def eyes_world(cfg: DepthEstimationConfig, projection: PerspectiveProjection) -> BinocularEyes:
    """The eyes of ``projection`` at ``init_deg`` on the targets of :func:`draw_targets`, with image noise ``noise_image``."""
    noise = plant_noise(cfg.proprio, cfg.noise_image, ["image"])
    return BinocularEyes(
        projection, draw_targets(cfg), cfg.init_deg, limit_deg=cfg.limit_deg, dt=cfg.dt, noise=noise, device=cfg.device
    )


def estimation_errors(projection: PerspectiveProjection, target, believed, angles) -> dict[str, torch.Tensor]:
    """Relative depth error ``(…,)`` and the worst eye's fixation error ``(…,)`` (degrees)."""
    depth_rel = (believed[..., 1] - target[..., 1]).abs() / target[..., 1]
    off = torch.rad2deg(projection.fixation_angles(target.to(angles)) - angles).abs().amax(-1)
    return {"depth_error_rel": depth_rel, "fixation_error_deg": off}


def draw_top_view(ax, scene: dict, reach: float) -> None:
    """Draw :meth:`~.task.DepthEstimationTask.scene` on ``ax`` from above: the head frame, ``reach`` ahead."""
    for line, style in scene["arms"]:
        ax.plot(line[:, 0], line[:, 1], **style)
    for xy, _, size, colour in scene["objects"]:
        ax.plot(xy[0], xy[1], "o", color=colour, markersize=size / 2)
    ax.set_xlim(-0.6 * reach, 0.6 * reach)
    ax.set_ylim(-0.05 * reach, 1.05 * reach)
    ax.set_aspect("equal")
