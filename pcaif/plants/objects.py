"""Objects of the scene: balls, squares and targets moving in straight lines or on circles."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch

__all__ = ["ObjectSpec", "MovingObjects", "reflect"]

MOTIONS = ("static", "linear", "rotating")


def reflect(x: torch.Tensor, lo: torch.Tensor, hi: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Points of a straight line folded into the box ``[lo, hi]`` by mirrors at its walls, however far out they lie.

    A point past one wall is its mirror image ``2 hi − x`` (or ``2 lo − x``); a point past several is the
    triangle wave ``lo + w − |u − w|``, ``w = hi − lo``, ``u = (x − lo) mod 2w``, reflected ``⌊(x − lo) / w⌋`` times.

    Args:
        x, lo, hi: broadcastable tensors (e.g. ``(B, N, 2)``); an infinite wall never reflects.

    Returns:
        ``(folded, odd)``: the folded points, and for each coordinate whether it was reflected an odd number of
        times (its direction of travel is reversed).
    """
    inside = (x >= lo) & (x <= hi)
    once = torch.where(x < lo, 2 * lo - x, 2 * hi - x)  # past one wall: its mirror image
    single = ~inside & (once >= lo) & (once <= hi)
    width = hi - lo
    turns = torch.floor((x - lo) / width)
    folded = lo + width - (torch.remainder(x - lo, 2 * width) - width).abs()
    odd = single | (~inside & ~single & (torch.remainder(turns, 2) == 1))
    return torch.where(inside, x, torch.where(single, once, folded)), odd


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
            element), or ``None``; a linear object must start inside it, and is reflected at its walls
            however fast it moves (:func:`reflect`).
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
            if self.motion == "linear":
                self._check_start_inside(box)

    def _check_start_inside(self, box: torch.Tensor) -> None:
        start = torch.as_tensor(self.start, dtype=torch.float64)
        try:
            inside = bool(((start >= box[..., :2]) & (start <= box[..., 2:])).all())
        except RuntimeError:  # start and bounds for different batch sizes: MovingObjects names the mismatch
            return
        if not inside:
            raise ValueError(f"object '{self.name}': start {self.start} lies outside its bounds {self.bounds}")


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
        drawn = self.start + self.jitter[:, None] * noise
        inside, turned = reflect(drawn, self.lo, self.hi)  # a jittered start of a linear object stays in its box
        moving = self.moving[:, None]
        self.position = torch.where(moving, inside, drawn)
        self.vel = torch.where(moving & turned, -self.velocity, self.velocity)
        self.phase = self.phase0.expand(self.batch_size, n).clone()
        self._place_rotating()

    def _place_rotating(self) -> None:
        circle = self.center + self.radius[:, None] * torch.stack([self.phase.cos(), self.phase.sin()], dim=-1)
        self.position = torch.where(self.rotating[:, None], circle, self.position)

    def step(self) -> None:
        self.phase = self.phase + self.omega
        moved, turned = reflect(self.position + self.vel, self.lo, self.hi)
        moving = self.moving[:, None]
        self.vel = torch.where(moving & turned, -self.vel, self.vel)
        self.position = torch.where(moving, moved, self.position)
        self._place_rotating()
