"""Ready-made bodies: the proprioceptive pathway of a joint-angle arm and the IE-arm agent (Chapter 3)."""

from .ie_arm import (
    OBSTACLE_RADIUS,
    AttractorSettings,
    BodySettings,
    IEArm,
    IEArmSettings,
    IELinkSettings,
    JointLimitSettings,
    ObstacleConstraintSettings,
    PlannerSettings,
    PostureSettings,
    RepulsionSettings,
    VisionSettings,
    build_ie_arm,
    ie_proprio,
    scene_specs,
    start_at,
)
from .mujoco import MujocoBody, body_from_mujoco  # noqa: F401 (mujoco is imported on use)
from .proprio import ActuatorSettings, ProprioSettings, plant_noise, proprio_noise, proprio_pathway, select_self

__all__ = [
    "OBSTACLE_RADIUS",
    "ActuatorSettings",
    "AttractorSettings",
    "BodySettings",
    "IEArm",
    "IEArmSettings",
    "IELinkSettings",
    "JointLimitSettings",
    "ObstacleConstraintSettings",
    "PlannerSettings",
    "PostureSettings",
    "ProprioSettings",
    "RepulsionSettings",
    "VisionSettings",
    "build_ie_arm",
    "plant_noise",
    "ie_proprio",
    "proprio_noise",
    "proprio_pathway",
    "scene_specs",
    "select_self",
    "start_at",
]
