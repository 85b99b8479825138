"""``reach_avoid``: a 4-DoF arm reaches a ball while avoiding a square (``fig:example_reachavoid``).

Attraction and repulsion both act in the extrinsic frame (``pcaif.hierarchy``); see ``models/_ie.py``.

Status: without the obstacle the hand is within 20 of the ball from step 149 (final 0.03; reference:
step 223, final 0.02). With the obstacle it still crosses the square (``min_clearance`` < 0): the repulsion
moves the extrinsic beliefs, but with a stable ``Π_e`` (dt 0.3) the IE link is too loose for that push to
reach the angles, so the real arm (which follows the angles) stays ~25 units off the repelled frames.
"""

from __future__ import annotations

import dataclasses

from pcaif import register_task

from ._ie import IEArmConfig, ReachTargetsTask


@dataclasses.dataclass
class ReachAvoidConfig(IEArmConfig):
    steps: int = 400
    length_unit: float = 150.0
    init_deg: list[float] = dataclasses.field(default_factory=lambda: [90.0, 0.0, 0.0, 0.0])
    targets: list[dict] = dataclasses.field(default_factory=lambda: [{"name": "ball", "start": [280.0, 220.0], "link": -1}])
    obstacles: list[dict] = dataclasses.field(
        default_factory=lambda: [{"name": "square", "start": [170.0, 260.0], "radius": 35.0}]
    )


@register_task
class ReachAvoidTask(ReachTargetsTask):
    name = "reach_avoid"
    summary = "4-DoF IE arm: reach a ball, avoid a square (fig:example_reachavoid) [avoidance open: crosses the square]"
    config_cls = ReachAvoidConfig
