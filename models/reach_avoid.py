"""``reach_avoid``: a 4-DoF arm reaches a ball while avoiding a square (``fig:example_reachavoid``).

The square sits between the arm and the ball. With attraction and repulsion in the extrinsic frame alone
(``--set planner.enabled=false``) the real arm, which follows the angles and their velocities, lags the
repelled frames and crosses the square. So the agent first plans a path of postures around the square
from its initial beliefs (:class:`~pcaif.hierarchy.PosturePlanner`) and its angles follow it
(:class:`~pcaif.hierarchy.PosturePath`). The scene and settings are in ``configs/reach_avoid.yaml``.
"""

from __future__ import annotations

from ._ie import ReachTargetsTask


class ReachAvoidTask(ReachTargetsTask):
    name = "reach_avoid"
    summary = "4-DoF IE arm: reach a ball, avoid a square (fig:example_reachavoid), along a planned path of postures"
