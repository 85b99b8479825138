"""Hierarchies of units: intrinsic–extrinsic modules over chains and trees."""

from .ie import EXTRINSIC_DIM, PlanarIE
from .planning import PosturePath, PosturePlan, PosturePlanner
from .projection import PerspectiveProjection
from .units import (
    CircleAttractor,
    ExtrinsicAttractor,
    IELink,
    JointLimits,
    LineAttractor,
    LinkAttractor,
    ObstacleDepth,
    OrientationHold,
    Repulsion,
    SumDynamics,
    ie_units,
)

__all__ = ["CircleAttractor", "EXTRINSIC_DIM", "ExtrinsicAttractor", "IELink", "LineAttractor", "OrientationHold", "PlanarIE"]
__all__ += ["JointLimits", "LinkAttractor", "ObstacleDepth", "Repulsion", "SumDynamics", "ie_units"]
__all__ += ["PerspectiveProjection", "PosturePath", "PosturePlan", "PosturePlanner"]
