"""Objects of the scene: balls, squares and targets moving in straight lines or on circles."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch

__all__ = ["ObjectSpec", "MovingObjects"]

MOTIONS = ("static", "linear", "rotating")


@dataclass
class ObjectSpec:
    """One object.

    Attributes:
        name: key of its observations (``name`` position, ``name + "_angle"`` phase of a rotating object).
        shape: ``"ball"`` or ``"square"`` (drawing only).
        motion: ``"static"``, ``"linear"`` (``velocity`` per step, reflected at ``bounds``; like
            ``start``, one velocity or one per batch element) or
            ``"rotating"`` (about ``center`` at ``radius``, from ``phase_deg`` by ``angular_speed_deg`` a step).
        start: initial position (static and linear): ``[x, y]``, or one ``[x, y]`` per batch element
            (``B`` different scenes in one call).
        start_jitter: std of a Gaussian perturbation of ``start`` drawn from the plant's generator.
        bounds: ``[xmin, ymin, xmax, ymax]`` box that a linear object bounces in (or one box per batch
            element), or ``None``.
        size: radius (ball) or half side (square), for drawing and clearance.
    """

    name: str
    shape: str = "ball"
    motion: str = "static"
    start: list[float] = field(default_factory=lambda: [0.0, 0.0])
    velocity: list[float] = field(default_factory=lambda: [0.0, 0.0])
    start_jitter: float = 0.0
    bounds: list[float] | None = None
    center: list[float] = field(default_factory=lambda: [0.0, 0.0])
    radius: float = 1.0
    phase_deg: float = 0.0
    angular_speed_deg: float = 0.0
    size: float = 10.0

    def __post_init__(self):
        if self.motion not in MOTIONS:
            raise ValueError(f"object '{self.name}': motion must be one of {MOTIONS}, got '{self.motion}'")
        if self.bounds is not None:
            box = torch.as_tensor(self.bounds, dtype=torch.float64)
            if box.dim() not in (1, 2) or box.shape[-1] != 4 or not (box[..., :2] < box[..., 2:]).all():
                raise ValueError(
                    f"object '{self.name}': bounds must be [xmin, ymin, xmax, ymax] (or one per batch element), got {self.bounds}"
                )


class MovingObjects:
    """The batched state of a list of objects: positions ``(B, N, 2)`` and rotating phases ``(B, N)``."""

    def __init__(self, specs: list[ObjectSpec], batch_size: int, dtype=None, device=None):
        self.specs = specs
        self.batch_size = batch_size
        opts = {"dtype": dtype or torch.get_default_dtype(), "device": device}
        self.start = self._per_batch([s.start for s in specs], "start", opts)
        self.velocity = self._per_batch([s.velocity for s in specs], "velocity", opts)
        self.jitter = torch.tensor([s.start_jitter for s in specs], **opts)
        self.center = torch.tensor([s.center for s in specs], **opts).reshape(-1, 2)
        self.radius = torch.tensor([s.radius for s in specs], **opts)
        self.phase0 = torch.tensor([math.radians(s.phase_deg) for s in specs], **opts)
        self.omega = torch.tensor([math.radians(s.angular_speed_deg) for s in specs], **opts)
        self.rotating = torch.tensor([s.motion == "rotating" for s in specs], dtype=torch.bool, device=device)
        self.moving = torch.tensor([s.motion == "linear" for s in specs], dtype=torch.bool, device=device)
        inf = float("inf")
        box = [s.bounds or [-inf, -inf, inf, inf] for s in specs]
        self.lo = self._per_batch([torch.as_tensor(b)[..., :2] for b in box], "bounds", opts)
        self.hi = self._per_batch([torch.as_tensor(b)[..., 2:] for b in box], "bounds", opts)

    def _per_batch(self, values: list, field: str, opts: dict) -> torch.Tensor:
        """``(B, N, 2)`` from one ``[x, y]`` or one per batch element for each object."""
        out = []
        for spec, value in zip(self.specs, values, strict=True):
            t = torch.as_tensor(value, **opts)
            if t.shape not in ((2,), (self.batch_size, 2)):
                raise ValueError(
                    f"object '{spec.name}': {field} must be [x, y] or one [x, y] per batch element "
                    f"({self.batch_size}), got shape {tuple(t.shape)}"
                )
            out.append(t.expand(self.batch_size, 2))
        return torch.stack(out, dim=1) if out else torch.zeros(self.batch_size, 0, 2, **opts)

    def reset(self, generator: torch.Generator) -> None:
        n = len(self.specs)
        noise = torch.randn((self.batch_size, n, 2), generator=generator, dtype=self.start.dtype, device=self.start.device)
        self.position = self.start + self.jitter[:, None] * noise
        self.vel = self.velocity.clone()
        self.phase = self.phase0.expand(self.batch_size, n).clone()
        self._place_rotating()

    def _place_rotating(self) -> None:
        circle = self.center + self.radius[:, None] * torch.stack([self.phase.cos(), self.phase.sin()], dim=-1)
        self.position = torch.where(self.rotating[:, None], circle, self.position)

    def step(self) -> None:
        self.phase = self.phase + self.omega
        moved = self.position + self.vel
        below, above = moved < self.lo, moved > self.hi
        moved = torch.where(below, 2 * self.lo - moved, torch.where(above, 2 * self.hi - moved, moved))
        self.vel = torch.where(below | above, -self.vel, self.vel)
        self.position = torch.where(self.moving[:, None], moved, self.position)
        self._place_rotating()
