"""Perspective projection onto the images of several eyes at once (``fig:example_camera``, Priorelli 2023c).

A planar (top-view) scene: eye ``i`` sits at ``e_i`` in the head frame (``x`` lateral, ``y`` depth) and
turns by its gaze angle ``θ_i`` (0 looks along ``+y``; positive toward ``+x``). The IE transformation of
``eq:kin_lkh``, with the eye's angle as the intrinsic state and the head-frame point ``p`` as the parent's
extrinsic state, gives the point in the eye's frame

    q_i = R(θ_i)ᵀ (p − e_i) = [cos θ_i Δx − sin θ_i Δy,  sin θ_i Δx + cos θ_i Δy] = [lateral, depth],

and a pinhole of focal length ``f`` projects it onto the eye's 1-D image (the non-affine ``T`` the
paper mentions after ``eq:kin_lkh``):

    u_i = f · q_lateral / q_depth.

Every eye (and every batch element) is one batched op. Positive ``u`` is to the right (``+x``) of the
gaze; ``u = 0`` means the eye fixates the point, i.e. ``θ_i = atan2(Δx, Δy)`` (:meth:`fixation_angles`).
"""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["PerspectiveProjection"]


class PerspectiveProjection(nn.Module):
    """Roto-translation into every eye's frame, then the pinhole ``u = f · lateral / depth``.

    Args:
        eye_positions: ``(N, 2)`` positions of the eyes in the head frame, or ``(N,)`` lateral positions
            on the baseline ``y = 0``.
        focal_length: ``f > 0``, in the units of the image.
        min_depth: ``None`` (default): a point at depth ``<= 0`` in an eye's frame (behind it, or on its
            lens plane) raises ``ValueError``. A positive value instead clamps the depth at ``min_depth``
            (the prediction stays finite, and its gradient with respect to the depth vanishes below it):
            use it for beliefs, which may stray behind an eye while they are being inferred.

    Raises:
        ValueError: non-positive ``focal_length`` or ``min_depth``, bad or non-finite ``eye_positions``.

    Example:
        >>> proj = PerspectiveProjection([-40.0, 40.0], focal_length=10.0)
        >>> proj(torch.zeros(1, 2), torch.tensor([[0.0, 100.0]]))  # both eyes straight ahead
        tensor([[ 4., -4.]])
    """

    def __init__(self, eye_positions, focal_length: float, min_depth: float | None = None):
        super().__init__()
        eyes = torch.as_tensor(eye_positions, dtype=torch.get_default_dtype())
        if eyes.dim() == 1:
            eyes = torch.stack([eyes, torch.zeros_like(eyes)], dim=-1)
        if eyes.dim() != 2 or eyes.shape[-1] != 2 or eyes.shape[0] < 1 or not torch.isfinite(eyes).all():
            raise ValueError(f"perspective projection: eye_positions must be finite, (N,) or (N, 2), got {eyes.tolist()}")
        if not focal_length > 0:
            raise ValueError(f"perspective projection: focal_length must be > 0, got {focal_length}")
        if min_depth is not None and not min_depth > 0:
            raise ValueError(f"perspective projection: min_depth must be > 0 (or None to raise), got {min_depth}")
        self.register_buffer("eyes", eyes)  # (N, 2)
        self.focal_length, self.min_depth = float(focal_length), min_depth

    @property
    def num_eyes(self) -> int:
        return self.eyes.shape[0]

    def _check(self, angles: torch.Tensor, points: torch.Tensor) -> None:
        if angles.shape[-1:] != (self.num_eyes,):
            raise ValueError(f"perspective projection: angles must be (..., N={self.num_eyes}), got {tuple(angles.shape)}")
        if points.shape[-1:] != (2,):
            raise ValueError(f"perspective projection: points must be (..., 2) or (..., N, 2), got {tuple(points.shape)}")

    def eye_frames(self, angles: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
        """``q_i = R(θ_i)ᵀ (p − e_i)``: ``(…, N)`` angles and ``(…, 2)`` points (one per eye: ``(…, N, 2)``) → ``(…, N, 2)``."""
        self._check(angles, points)
        if points.dim() == angles.dim():  # one point seen by every eye
            points = points.unsqueeze(-2)
        delta = points - self.eyes.to(points)  # (…, N, 2)
        c, s = torch.cos(angles), torch.sin(angles)
        dx, dy = delta[..., 0], delta[..., 1]
        return torch.stack([c * dx - s * dy, s * dx + c * dy], dim=-1)

    def pinhole(self, frames: torch.Tensor) -> torch.Tensor:
        """``u = f · lateral / depth`` of points in the eyes' frames: ``(…, N, 2)`` → ``(…, N)``."""
        depth = frames[..., 1]
        if self.min_depth is not None:
            depth = depth.clamp_min(self.min_depth)
        elif not bool((depth > 0).all()):
            bad = (depth <= 0).nonzero()[0].tolist()
            raise ValueError(
                f"perspective projection: point behind eye {bad[-1]} (depth {float(depth[tuple(bad)]):.4g} <= 0 in "
                f"its frame, index {bad}); the pinhole is undefined there (give min_depth to clamp instead)"
            )
        return self.focal_length * frames[..., 0] / depth

    def forward(self, angles: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
        """Images of ``points`` in every eye.

        Args:
            angles: ``(B, N)`` gaze angles (radians); points: ``(B, 2)`` head-frame points (or ``(B, N, 2)``).

        Returns:
            ``(B, N)`` image coordinates.
        """
        return self.pinhole(self.eye_frames(angles, points))

    def fixation_angles(self, points: torch.Tensor) -> torch.Tensor:
        """The gaze angles that fixate ``points`` (zero image): ``θ_i = atan2(Δx, Δy)``, ``(…, 2)`` → ``(…, N)``."""
        delta = points.unsqueeze(-2) - self.eyes.to(points)  # (…, N, 2)
        return torch.atan2(delta[..., 0], delta[..., 1])

    def fixation_point(self, angles: torch.Tensor, eps: float = 1e-8) -> torch.Tensor:
        """The point nearest to every gaze line (least squares; for two eyes, where they cross): ``(…, N)`` → ``(…, 2)``.

        ``NaN`` where the gaze lines are (nearly) parallel, e.g. both eyes looking straight ahead.
        """
        r = torch.stack([torch.cos(angles), -torch.sin(angles)], dim=-1)  # (…, N, 2) lateral axes
        a = (r.unsqueeze(-1) * r.unsqueeze(-2)).sum(-3)  # Σ r rᵀ  (…, 2, 2)
        b = (r * (r * self.eyes.to(r)).sum(-1, keepdim=True)).sum(-2)  # Σ r rᵀ e  (…, 2)
        det = a[..., 0, 0] * a[..., 1, 1] - a[..., 0, 1] * a[..., 1, 0]
        x = (a[..., 1, 1] * b[..., 0] - a[..., 0, 1] * b[..., 1]) / det
        y = (a[..., 0, 0] * b[..., 1] - a[..., 1, 0] * b[..., 0]) / det
        out = torch.stack([x, y], dim=-1)
        return torch.where((det.abs() > eps).unsqueeze(-1), out, torch.full_like(out, float("nan")))
