"""``deep_reach``: an 8-DoF IE tree (a 4-link arm with two 2-link fingers) brings a fingertip to a ball (Sec. 3.2).

The body is a branching tree (the palm has two children), so the hierarchy of ``pcaif.hierarchy`` runs
every link in one batched op; the attractor acts on the index fingertip's extrinsic frame only, and the
prediction errors it causes travel down the tree to every angle. See ``models/_ie.py``.
"""

from __future__ import annotations

import dataclasses

from pcaif import register_task

from ._ie import IEArmConfig, ReachTargetsTask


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


@dataclasses.dataclass
class DeepReachConfig(IEArmConfig):
    steps: int = 800
    length_unit: float = 80.0  # 70 is as good, 60 oscillates, the mean link length (52) diverges
    links: list[dict] = dataclasses.field(default_factory=lambda: [dict(spec) for spec in DEEP_ARM])
    targets: list[dict] = dataclasses.field(default_factory=lambda: [{"name": "ball", "start": [220.0, 120.0], "link": "index2"}])


@register_task
class DeepReachTask(ReachTargetsTask):
    name = "deep_reach"
    summary = "8-DoF IE tree (arm + two 2-link fingers): index fingertip to a ball (Sec. 3.2)"
    config_cls = DeepReachConfig


__all__ = ["DEEP_ARM", "DeepReachConfig", "DeepReachTask", "link"]
