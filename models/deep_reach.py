"""``deep_reach``: an 8-DoF IE tree (a 4-link arm with two 2-link fingers) brings a fingertip to a ball (Sec. 3.2).

Described in ``docs/tasks.md``.
"""

from __future__ import annotations

from ._ie import ReachTargetsTask


def link(name: str, parent, length: float, init_deg: float, limits_deg: list[float]) -> dict:
    """One link of a body spec (``pcaif.kinematics.LinkSpec`` fields), as a config entry."""
    return {"name": name, "parent": parent, "length": length, "init_deg": init_deg, "limits_deg": limits_deg}


DEEP_ARM = [
    link("shoulder", -1, 100.0, 60.0, [-90.0, 180.0]),
    link("elbow", "shoulder", 90.0, 30.0, [-10.0, 150.0]),
    link("wrist", "elbow", 60.0, 0.0, [-60.0, 60.0]),
    link("palm", "wrist", 40.0, 0.0, [-45.0, 45.0]),
    link("index1", "palm", 30.0, 30.0, [-20.0, 90.0]),
    link("index2", "index1", 25.0, 0.0, [0.0, 90.0]),
    link("thumb1", "palm", 30.0, -30.0, [-90.0, 20.0]),
    link("thumb2", "thumb1", 25.0, 0.0, [-90.0, 0.0]),
]


class DeepReachTask(ReachTargetsTask):
    name = "deep_reach"
    summary = "8-DoF IE tree (arm + two 2-link fingers): index fingertip to a ball (Sec. 3.2)"

    @classmethod
    def defaults(cls) -> dict:
        return {"body": {"links": [dict(spec) for spec in DEEP_ARM]}}


__all__ = ["DEEP_ARM", "DeepReachTask", "link"]
