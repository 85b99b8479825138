"""Angles sensed as cosines and sines (as Gymnasium's MuJoCo tasks give them), made continuous across ±π."""

from __future__ import annotations

import math
from collections.abc import Mapping

import torch

from .errors import check_shape
from .sensors import HistorySensor, backward_differences

__all__ = ["AngleSensor", "unwrap_angles"]

TWO_PI = 2 * math.pi


def unwrap_angles(cos: torch.Tensor, sin: torch.Tensor, previous: torch.Tensor | None = None) -> torch.Tensor:
    """``θ = atan2(sin, cos) + 2πk``, with the integer ``k`` that puts ``θ`` closest to ``previous``.

    Without ``previous`` the angles are wrapped to ``(−π, π]``. With it, a joint that turns past ``±π``
    keeps counting (``3.1 → 3.2``, not ``3.1 → −3.08``), provided it moved less than ``π`` since ``previous``.

    Args:
        cos, sin: ``(B, J)`` cosines and sines (their norm need not be 1: only the direction is read).
        previous: ``(B, J)`` angles of the previous sample, or ``None``.

    Returns:
        ``(B, J)`` angles in radians.

    Raises:
        ValueError: an argument is not a finite ``(B, J)`` tensor, or its shape differs from ``cos``'s; the
            message names the argument and its shape.
    """
    _check_angle_input("unwrap_angles: cos", cos, None)
    _check_angle_input("unwrap_angles: sin", sin, cos.shape)
    if previous is not None:
        _check_angle_input("unwrap_angles: previous", previous, cos.shape)
    angles = torch.atan2(sin, cos)  # [−π, π]
    angles = torch.where(angles <= -math.pi, angles + TWO_PI, angles)  # (−π, π]
    if previous is None:
        return angles
    return angles + TWO_PI * torch.round((previous - angles) / TWO_PI)


def _check_angle_input(name: str, value: torch.Tensor, shape: torch.Size | None) -> None:
    """``ValueError`` naming ``name`` and its shape unless ``value`` is a finite 2-D tensor (of ``shape`` if given)."""
    check_shape(name, value, (None, None) if shape is None else tuple(shape))
    if not torch.isfinite(value).all():
        raise ValueError(f"{name}: shape {tuple(value.shape)} contains NaN or Inf")


class AngleSensor(HistorySensor):
    """One modality of one unit: joint angles read from two observation keys holding their cosines and sines.

    The angles are unwrapped against the previous sample (:func:`unwrap_angles`), so a joint that turns past
    ``±π`` gives a continuous signal; the first sample after :meth:`reset` is wrapped to ``(−π, π]``. It keeps
    the contract of :class:`~pcaif.core.sensors.Sensor` (and can sit in a :class:`~pcaif.core.sensors.SensorMap`
    beside it): :meth:`read` returns ``(observation (B, Ko, J), pending history)`` without changing the sensor,
    :meth:`commit` stores the history once the agent's step succeeded, :meth:`reset` forgets it.

    Args:
        cos_key, sin_key: observation keys of the ``(B, J)`` cosines and sines.
        unit: receiving unit; modality: its likelihood.
        velocity_key: observation key of the ``(B, J)`` joint velocities, read as order 1 (``Ko = 2``) as they
            are (in the agent's time units: scale them in the observation map if they are not).
        dt: time between samples, in the agent's time units; used by the backward differences when
            ``orders > 1`` and there is no ``velocity_key``.
        orders: number of orders ``Ko``; default 2 with a ``velocity_key``, else 1. Without a ``velocity_key``,
            order ``k`` is the ``k``-th backward difference of the unwrapped angles divided by ``dtᵏ`` (zero
            until enough samples arrived).

    Raises:
        ValueError (from :meth:`read`): a key is missing, or its value is not a finite ``(B, J)`` tensor of the
            cosines' shape, or its batch differs from the stored previous angles' (call :meth:`reset` first);
            the message names the key and the shape.
    """

    def __init__(
        self,
        cos_key: str,
        sin_key: str,
        unit: str,
        modality: str,
        velocity_key: str | None = None,
        dt: float = 1.0,
        orders: int | None = None,
    ):
        super().__init__()
        orders = (2 if velocity_key else 1) if orders is None else orders
        if orders < 1 or (velocity_key is not None and orders != 2):
            raise ValueError(f"angle sensor '{unit}/{modality}': orders={orders} (2 with a velocity_key, else at least 1)")
        self.cos_key, self.sin_key, self.velocity_key = cos_key, sin_key, velocity_key
        self.sources = [cos_key, sin_key] + ([velocity_key] if velocity_key else [])
        self.unit, self.modality = unit, modality
        self.orders, self.dt = orders, dt  # the history: (B, orders, J) unwrapped angles (one with a velocity key)

    @property
    def _kept(self) -> int:
        """Number of past angle samples the sensor keeps."""
        return 1 if self.velocity_key else self.orders

    def read(self, obs: Mapping[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """Return the observation ``(B, Ko, J)`` and the new history ``(B, K, J)`` (stored by :meth:`commit`)."""
        cos, sin, velocity = self._inputs(obs)
        previous = self.history[:, 0] if self.count > 0 else None
        angles = unwrap_angles(cos, sin, previous)  # (B, J)
        if previous is None:
            history = angles.unsqueeze(1).expand(-1, self._kept, -1).clone()
        else:
            history = torch.cat([angles.unsqueeze(1), self.history[:, :-1]], dim=1)
        if velocity is not None:
            return torch.stack([angles, velocity], dim=1), history
        n = int(min(self.count.item() + 1, self.orders))
        return backward_differences(angles, history, self.dt, self.orders, n), history

    def _inputs(self, obs: Mapping[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor | None]:
        """The checked ``(B, J)`` cosines, sines and velocities (``None`` without a velocity key)."""
        name = f"angle sensor '{self.unit}/{self.modality}'"
        for key in self.sources:
            if key not in obs:
                raise ValueError(f"{name}: observation '{key}' missing (got {sorted(obs)})")
        cos = obs[self.cos_key]
        _check_angle_input(f"{name}: observation '{self.cos_key}'", cos, None)
        for key in self.sources[1:]:
            _check_angle_input(f"{name}: observation '{key}'", obs[key], cos.shape)
        if self.count > 0 and self.history is not None and self.history.shape[0] != cos.shape[0]:
            raise ValueError(
                f"{name}: observation '{self.cos_key}' of shape {tuple(cos.shape)} has batch {cos.shape[0]}, but the "
                f"previous angles have batch {self.history.shape[0]} (call reset() first)"
            )
        return cos, obs[self.sin_key], obs[self.velocity_key] if self.velocity_key else None
