"""Generative processes (plants)."""

from .arm import ArmWorld
from .base import Observation, Plant
from .eyes import BinocularEyes
from .objects import MovingObjects, ObjectSpec
from .wrapper import PlantWrapper

__all__ = ["ArmWorld", "BinocularEyes", "MovingObjects", "ObjectSpec", "Observation", "Plant", "PlantWrapper"]
