"""The settings of ``reacher``."""

from __future__ import annotations

import dataclasses

from pcaif.bodies import ActuatorSettings, PostureSettings

from .._ie import IEArmConfig


def _torque() -> ActuatorSettings:
    return ActuatorSettings(kind="torque")


def _posture() -> PostureSettings:
    return PostureSettings(enabled=True)


@dataclasses.dataclass
class ReacherConfig(IEArmConfig):
    """Gymnasium's ``Reacher-v5``: ``batch_size`` episodes at once, env ``i`` seeded ``seed + i``; one episode is ``steps`` (50).

    The body (link lengths, joint ranges), the target of each episode, and the actuators' inertia (armature
    and link inertia at the start posture), damping and gear come from the MuJoCo model and the first
    observation (:func:`~pcaif.bodies.body_from_mujoco`), so ``body``, ``targets`` and the actuator's
    constants here are not read.

    Attributes:
        baseline: also run the analytic-IK + PD controller (:mod:`models.reacher.baseline`) on the same episodes.
        learn_kinematics: learn the link lengths first, from ``learn_steps`` random-action steps
            (:mod:`models.reacher.learned`, the ``learn_kinematics`` job's free energy), and reach with them.
    """

    steps: int = 50
    batch_size: int = 100
    seed: int = 100
    actuator: ActuatorSettings = dataclasses.field(default_factory=_torque)
    posture: PostureSettings = dataclasses.field(default_factory=_posture)
    baseline: bool = True
    learn_kinematics: bool = False
    learn_steps: int = 1000

    def check(self) -> None:
        super().check()
        self.require_at_least(10, "learn_steps")
