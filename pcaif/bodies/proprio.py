"""The proprioceptive pathway of a joint-angle body: likelihood, sensor and reflex arc (``eq:motor``)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import torch

from ..core import Likelihood, LinearActionMap, Precision, Sensor, TorqueActionMap
from ..core.settings import ConfigError, Settings

__all__ = ["ActuatorSettings", "ProprioSettings", "plant_noise", "proprio_noise", "proprio_pathway", "select_self"]

ACTUATORS = ("velocity", "torque")


@dataclasses.dataclass
class ActuatorSettings(Settings):
    """What the commands drive: joint velocities, or torques of joints ``I θ̈ = g a − b θ̇``.

    The plant's constants as declared to the agent (:class:`~pcaif.TorqueActionMap`) and, for a simulated
    arm, as the plant (:class:`~pcaif.plants.TorqueArm`) has them; per joint, or one value for all.

    Attributes:
        kind: ``velocity`` or ``torque``.
        inertia, damping, gear: of each torque joint (empty: 1, 0.5 and 1).
        limit: bound of ``|a|`` (0: none; a torque joint's default is 1).
        response_steps: plant steps in which a torque joint corrects a proprioceptive error.
    """

    kind: str = "velocity"
    inertia: list[float] = dataclasses.field(default_factory=list)
    damping: list[float] = dataclasses.field(default_factory=list)
    gear: list[float] = dataclasses.field(default_factory=list)
    limit: float = 0.0
    response_steps: float = 2.0

    def check(self) -> None:
        self.require_positive("response_steps")
        if self.kind not in ACTUATORS:
            raise ConfigError(f"kind must be one of {list(ACTUATORS)}, got '{self.kind}'")
        self.require_nonnegative("limit")

    def constants(self, joints: int) -> dict[str, list[float]]:
        """``{inertia, damping, gear}`` for ``joints`` joints (defaults filled in, one value spread)."""
        out = {}
        for name, default in (("inertia", 1.0), ("damping", 0.5), ("gear", 1.0)):
            values = getattr(self, name) or [default]
            if len(values) not in (1, joints):
                raise ConfigError(f"{name}: one value or one per joint ({joints}), got {len(values)}")
            out[name] = list(values) * (joints if len(values) == 1 else 1)
        return out

    def bound(self) -> float | None:
        """The command bound, ``None`` for none."""
        if self.limit > 0:
            return self.limit
        return 1.0 if self.kind == "torque" else None


@dataclasses.dataclass
class ProprioSettings(Settings):
    """Joint angles and velocities observed as two temporal orders, and the reflex arc that acts on them.

    Attributes:
        pi: precision of the joint-angle observation (radians⁻²).
        pi_vel: precision of the joint-velocity observation; it damps the reflex arc.
        dt_action: step of the action update ``a ← a − Δt_a (∂õ_p/∂a)ᵀ Π_p ε_p`` (``eq:motor``).
        noise_deg: std of the plant's angle noise (degrees).
    """

    pi: float = 1.0
    pi_vel: float = 0.5
    dt_action: float = 2.0
    noise_deg: float = 0.0

    def check(self) -> None:
        self.require_positive("pi", "pi_vel", "dt_action")
        self.require_nonnegative("noise_deg")


def select_self(x: torch.Tensor, v=None) -> torch.Tensor:
    """``g_p``: the joint angles of the self (entity 0 of a ``(B, N, J)`` state, or a ``(B, J)`` state)."""
    return x[:, 0] if x.dim() == 3 else x


def proprio_pathway(settings: ProprioSettings, dt: float, unit: str, joints: int, actuator: ActuatorSettings | None = None):
    """``(likelihood, sensor, action map)`` of ``joints`` angles of ``unit`` observed with their velocities.

    For velocity control (the default) ``o_{t+1} = o_t + dt a`` and ``o' = a``, so ``∂õ_p/∂a = [dt, 1]``; for
    torque control the action map is a :class:`~pcaif.TorqueActionMap` of the ``actuator``'s constants (the
    unit then needs three orders).
    """
    pi = torch.tensor([settings.pi, settings.pi_vel]).view(2, 1).expand(2, joints).clone()
    likelihood = Likelihood(select_self, Precision(pi, name=f"{unit}/proprio"), linear=True)
    sensor = Sensor(["joint_angles", "joint_velocities"], unit, "proprio", dt=dt)
    actuator = ActuatorSettings() if actuator is None else actuator
    if actuator.kind == "torque":
        action_map = TorqueActionMap(
            unit,
            "proprio",
            joints,
            dt=dt,
            precision=pi,
            limits=actuator.bound(),
            response_steps=actuator.response_steps,
            **actuator.constants(joints),
        )
    else:
        action_map = LinearActionMap(unit, "proprio", joints, jacobian=[dt, 1.0], limits=actuator.bound())
    return likelihood, sensor, action_map


def proprio_noise(settings: ProprioSettings) -> dict[str, float]:
    """The plant's noise of the joint angles (radians), as :class:`~pcaif.ArmWorld` takes it."""
    return {"joint_angles": math.radians(settings.noise_deg)} if settings.noise_deg > 0 else {}


def plant_noise(settings: ProprioSettings, std: float = 0.0, seen: Sequence[str] = ()) -> dict[str, float]:
    """The plant's noise: the joint angles' (:func:`proprio_noise`) and, when ``std`` > 0, ``std`` on every
    observation named in ``seen`` (positions, images)."""
    noise = proprio_noise(settings)
    if std > 0:
        noise.update({key: std for key in seen})
    return noise
