"""``reach_avoid``: a 4-DoF arm reaches a ball while avoiding a square (``fig:example_reachavoid``).

The square sits between the arm and the ball: with attraction and repulsion in the extrinsic frame alone
(``--set plan_path=false``) the hand is within 20 of the ball from step 118 but the arm crosses the
square (``min_clearance`` −34), since the real arm follows the angles and their velocities, which lag the
repelled frames. By default the agent first plans a path of postures around the square from its
initial beliefs (:class:`~pcaif.hierarchy.PosturePlanner`, links penalised nearer than 30 to the edge) and its angles
follow it (:class:`~pcaif.hierarchy.PosturePath`): within 20 from step 66, final error 0.012,
``min_clearance`` 20.2 at seed 0 (seeds 1 and 2: step 61, 0.013, 15.7; reference: step 223, final 0.02,
clearance 73). See ``models/_ie.py``.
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
    plan_path: bool = True  # a path of postures around the square (PosturePlanner), followed by the angles
    pi_plan: float = 4.0
    plan_speed: float = 0.4
    init_deg: list[float] = dataclasses.field(default_factory=lambda: [90.0, 0.0, 0.0, 0.0])
    targets: list[dict] = dataclasses.field(default_factory=lambda: [{"name": "ball", "start": [280.0, 220.0], "link": -1}])
    obstacles: list[dict] = dataclasses.field(
        default_factory=lambda: [{"name": "square", "start": [170.0, 260.0], "radius": 35.0}]
    )


@register_task
class ReachAvoidTask(ReachTargetsTask):
    name = "reach_avoid"
    summary = "4-DoF IE arm: reach a ball, avoid a square (fig:example_reachavoid), along a planned path of postures"
    config_cls = ReachAvoidConfig
