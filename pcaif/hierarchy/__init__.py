"""Hierarchies of units: intrinsic–extrinsic modules over chains and trees."""

from .constraints import JointLimits, ObstacleDepth, OrientationHold
from .dynamics import CircleAttractor, ExtrinsicAttractor, LineAttractor, LinkAttractor, Repulsion, SumDynamics
from .ie import EXTRINSIC_DIM, IELink, PlanarIE, ie_units
from .planning import PosturePath, PosturePlan, PosturePlanner
from .posture import (
    PostureAttractor,
    PostureLimits,
    PostureReach,
    TrackVelocity,
    bent_posture,
    link_reach,
    refined_posture,
    sampled_posture,
)
from .projection import PerspectiveProjection
from .tools import Follow, OrientationNorm, VirtualLink, rototranslate, virtual_units

__all__ = ["CircleAttractor", "EXTRINSIC_DIM", "ExtrinsicAttractor", "IELink", "LineAttractor", "OrientationHold", "PlanarIE"]
__all__ += ["JointLimits", "LinkAttractor", "ObstacleDepth", "Repulsion", "SumDynamics", "ie_units"]
__all__ += ["PerspectiveProjection", "PosturePath", "PosturePlan", "PosturePlanner"]
__all__ += ["Follow", "OrientationNorm", "VirtualLink", "rototranslate", "virtual_units"]
__all__ += ["PostureAttractor", "PostureLimits", "PostureReach", "TrackVelocity", "bent_posture", "link_reach"]
__all__ += ["refined_posture", "sampled_posture"]
