"""``human_body``: a 23-DoF planar body brings both hands and the head to targets while a ball sweeps in from the side

Described in ``docs/tasks.md``.
"""

from __future__ import annotations

from ._ie import ReachTargetsTask
from .deep_reach import link


def human() -> list[dict]:
    """The 23-link body (plant units ≈ cm)."""
    links = [
        link("spine1", -1, 50.0, 90.0, [60.0, 120.0]),
        link("spine2", "spine1", 50.0, 0.0, [-30.0, 30.0]),
        link("chest", "spine2", 40.0, 0.0, [-30.0, 30.0]),
        link("neck", "chest", 20.0, 0.0, [-45.0, 45.0]),
        link("head", "neck", 25.0, 0.0, [-45.0, 45.0]),
    ]
    for side, sign in (("l", 1.0), ("r", -1.0)):
        links += [
            link(f"{side}_clavicle", "chest", 25.0, sign * 90.0, sorted([sign * 60.0, sign * 120.0])),
            link(f"{side}_upper_arm", f"{side}_clavicle", 55.0, sign * 80.0, [-180.0, 180.0]),
            link(f"{side}_forearm", f"{side}_upper_arm", 50.0, sign * 10.0, sorted([0.0, sign * 150.0])),
            link(f"{side}_hand", f"{side}_forearm", 20.0, 0.0, [-60.0, 60.0]),
            link(f"{side}_fingers", f"{side}_hand", 10.0, 0.0, [-60.0, 60.0]),
        ]
    for side, sign in (("l", 1.0), ("r", -1.0)):
        links += [
            link(f"{side}_thigh", -1, 80.0, -90.0 - sign * 10.0, [-150.0, -30.0]),
            link(f"{side}_shin", f"{side}_thigh", 75.0, sign * 10.0, [-150.0, 150.0]),
            link(f"{side}_foot", f"{side}_shin", 25.0, -sign * 90.0, [-120.0, 120.0]),
            link(f"{side}_toes", f"{side}_foot", 10.0, 0.0, [-45.0, 45.0]),
        ]
    return links


class HumanBodyTask(ReachTargetsTask):
    name = "human_body"
    summary = "23-DoF IE body: both hands and the head to targets, a ball sweeping in from the side (fig:example_matrix)"

    @classmethod
    def defaults(cls) -> dict:
        return {"body": {"links": human()}}


__all__ = ["HumanBodyTask", "human"]
