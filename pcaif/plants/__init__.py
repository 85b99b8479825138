"""Generative processes (plants)."""

from .arm import ArmWorld
from .base import Observation, Plant
from .eyes import BinocularEyes
from .grasp import GraspWorld
from .gym import GymPlant, reacher_observation  # noqa: F401 (gymnasium is imported on use)
from .objects import MovingObjects, ObjectSpec
from .tool import ToolWorld
from .torque import TorqueArm
from .wrapper import ObservationWrapper, PlantWrapper, innermost

__all__ = [
    "ArmWorld",
    "BinocularEyes",
    "GraspWorld",
    "MovingObjects",
    "ObjectSpec",
    "Observation",
    "Plant",
    "ObservationWrapper",
    "PlantWrapper",
    "innermost",
    "ToolWorld",
    "TorqueArm",
]
