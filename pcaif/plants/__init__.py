"""Generative processes (plants)."""

from .arm import ArmWorld
from .base import Observation, Plant
from .objects import MovingObjects, ObjectSpec

__all__ = ["ArmWorld", "MovingObjects", "ObjectSpec", "Observation", "Plant"]
