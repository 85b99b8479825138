"""A planar arm whose joints are driven by torques: ``I θ̈ = g clip(a, ±limit) − b θ̇``, each joint on its own."""

from __future__ import annotations

from collections.abc import Sequence

import torch

from .arm import ArmWorld

__all__ = ["TorqueArm"]


class TorqueArm(ArmWorld):
    """:class:`ArmWorld` with second-order joints: the command is a torque, the state angles and velocities.

    Each step integrates ``θ̇ ← θ̇ + Δt (g clip(a, ±limit) − b θ̇) / I`` then ``θ ← θ + Δt θ̇`` (semi-implicit
    Euler, stable for ``Δt b / I < 2``); a joint that reaches a limit stops there (its velocity is zeroed).
    The joints do not couple: a chain of motors with their own inertia, not a rigid-body simulation.

    Args:
        inertia, damping, gear: ``(J,)`` or scalars, > 0, >= 0 and > 0.
        torque_limit: bound of ``|a|``.
        **kwargs: as :class:`ArmWorld`.
    """

    def __init__(
        self,
        lengths: Sequence[float],
        init_angles_deg: Sequence[float],
        *,
        inertia: float | Sequence[float] = 1.0,
        damping: float | Sequence[float] = 0.5,
        gear: float | Sequence[float] = 1.0,
        torque_limit: float = 1.0,
        **kwargs,
    ):
        super().__init__(lengths, init_angles_deg, **kwargs)
        joints = self.joints
        as_joint = {}
        for name, value in (("inertia", inertia), ("damping", damping), ("gear", gear)):
            t = torch.as_tensor(value, dtype=self.lengths.dtype, device=self.lengths.device).expand(joints).clone()
            if not bool(torch.isfinite(t).all()) or bool((t < 0).any()) or (name != "damping" and bool((t == 0).any())):
                raise ValueError(
                    f"torque arm: {name} must be {'>= 0' if name == 'damping' else '> 0'} for each of {joints} joints, got {value}"
                )
            as_joint[name] = t
        if not torque_limit > 0:
            raise ValueError(f"torque arm: torque_limit must be > 0, got {torque_limit}")
        self.inertia, self.damping, self.gear, self.torque_limit = (
            as_joint["inertia"],
            as_joint["damping"],
            as_joint["gear"],
            torque_limit,
        )

    _COMMAND = "arm torque"

    def _move(self, torque: torch.Tensor) -> None:
        torque = self.gear * torque.clamp(-self.torque_limit, self.torque_limit)
        velocities = self.velocities + self.dt * (torque - self.damping * self.velocities) / self.inertia
        new = torch.clamp(self.angles + self.dt * velocities, self.lo, self.hi)
        stopped = (new <= self.lo) | (new >= self.hi)
        self.velocities = torch.where(stopped, torch.zeros_like(velocities), velocities)
        self.angles = new
