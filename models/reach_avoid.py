"""``reach_avoid``: a 4-DoF arm reaches a ball while avoiding a square (``fig:example_reachavoid``).

Described in ``docs/tasks.md``.
"""

from __future__ import annotations

from ._ie import ReachTargetsTask


class ReachAvoidTask(ReachTargetsTask):
    name = "reach_avoid"
    summary = "4-DoF IE arm: reach a ball, avoid a square (fig:example_reachavoid), along a planned path of postures"
