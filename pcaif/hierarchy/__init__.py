"""Hierarchies of units: intrinsic–extrinsic modules over chains and trees."""

from .ie import EXTRINSIC_DIM, PlanarIE
from .units import ExtrinsicAttractor, IELink, Repulsion, SumDynamics, ie_units

__all__ = ["EXTRINSIC_DIM", "ExtrinsicAttractor", "IELink", "PlanarIE", "Repulsion", "SumDynamics", "ie_units"]
