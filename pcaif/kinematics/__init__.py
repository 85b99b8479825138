"""Kinematics as pure functions of tensors: planar chains, trees, and the IE transformations."""

from .planar import planar_forward_kinematics
from .tree import BodySpec, LinkSpec, chain, tree_forward_kinematics

__all__ = ["BodySpec", "LinkSpec", "chain", "planar_forward_kinematics", "tree_forward_kinematics"]
