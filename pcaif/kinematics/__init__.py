"""Kinematics as pure functions of tensors: planar chains, trees, and the IE transformations."""

from .planar import closest_points_on_segments, planar_forward_kinematics
from .tree import BodySpec, LinkSpec, chain, tree_forward_kinematics

__all__ = ["BodySpec", "LinkSpec", "chain", "closest_points_on_segments", "planar_forward_kinematics", "tree_forward_kinematics"]
