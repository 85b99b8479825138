"""``reach_avoid``: a 4-DoF arm reaches a ball while avoiding a square (``fig:example_reachavoid``).

Attraction and repulsion both act in the extrinsic frame (``pcaif.hierarchy``); see ``models/_ie.py``.

Status: the hand is within 20 of the ball from step 118 (final 0.13; reference: step 223, final 0.02),
with ``Π_e`` 3 integrated in 4 substeps. It still crosses the square (``min_clearance`` < 0): the repulsion
moves the extrinsic beliefs, but the real arm follows the angles (and their velocities), which lag the
repelled frames. ``--set pi_obstacles=3 repulsion_gain=0`` (an obstacle constraint on the frames and on
the angles' kinematics, ``ObstacleDepth``) keeps the arm out (clearance 10.7 in 600 steps), but the arm
then rests on the square, 91 from the ball.
"""

from __future__ import annotations

import dataclasses

from pcaif import register_task

from ._ie import IEArmConfig, ReachTargetsTask


@dataclasses.dataclass
class ReachAvoidConfig(IEArmConfig):
    steps: int = 400
    length_unit: float = 150.0
    substeps: int = 4  # a stiffer IE link (pi_extrinsic 3), stable in four Euler steps a plant step
    pi_extrinsic: float = 3.0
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
