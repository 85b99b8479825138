"""``kinematic_tree``: a 28-DoF IE tree reaches four targets with the tips of its four branches (``fig:example_octopus``).

Described in ``docs/tasks.md``.
"""

from __future__ import annotations

from ._ie import ReachTargetsTask


def segment(links: list[dict], prefix: str, parent, n: int, length: float, first_deg: float) -> str:
    """Append a serial segment of ``n`` links named ``prefix1…prefixN`` to ``links``; returns the last name."""
    for k in range(n):
        name = f"{prefix}{k + 1}"
        limits = [-120.0, 120.0] if k == 0 else [-90.0, 90.0]
        links.append(
            {"name": name, "parent": parent, "length": length, "init_deg": first_deg if k == 0 else 0.0, "limits_deg": limits}
        )
        parent = name
    return parent


def octopus() -> list[dict]:
    """The 28-link tree: trunk (4 × 60, upward), branches ``l``/``r`` (4 × 45, ±30°), tips ``la``…``rb`` (4 × 30, ±25°)."""
    links: list[dict] = []
    trunk = segment(links, "trunk", -1, 4, 60.0, 90.0)
    for side, angle in (("l", 30.0), ("r", -30.0)):
        branch = segment(links, side, trunk, 4, 45.0, angle)
        for tip, tip_angle in (("a", 25.0), ("b", -25.0)):
            segment(links, f"{side}{tip}", branch, 4, 30.0, tip_angle)
    return links


class KinematicTreeTask(ReachTargetsTask):
    name = "kinematic_tree"
    summary = "28-DoF IE tree: four branch tips to four targets (fig:example_octopus)"

    @classmethod
    def defaults(cls) -> dict:
        return {"body": {"links": octopus()}}


__all__ = ["KinematicTreeTask", "octopus", "segment"]
