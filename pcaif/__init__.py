"""pcaif: hierarchical active inference and predictive coding in PyTorch.

Units hold beliefs over generalized coordinates; an :class:`Agent` sums their precision-weighted
prediction errors into one free energy and descends it with a single autograd call a step, acting
through a reflex arc (:class:`ActionMap`). Plants are the generative process; :func:`rollout` is the
one control loop.
"""

from .config import ConfigError, TaskConfig
from .core import (
    ActionMap,
    Agent,
    AgentGroup,
    Attractor,
    Constraint,
    DataError,
    DivergenceError,
    Intentions,
    Likelihood,
    LinearActionMap,
    Precision,
    Prior,
    Sensor,
    SensorMap,
    StepOutput,
    TorqueActionMap,
    Unit,
    gaussian_energy,
    generalized_prediction,
    shift,
)
from .kinematics import planar_forward_kinematics
from .plants import ArmWorld, ObjectSpec, Plant
from .rollout import Callback, Recorder, RolloutResult, rollout
from .tasks import Task, get_task, list_tasks, register_task

__version__ = "0.1.0"

__all__ = [
    "ActionMap",
    "Agent",
    "AgentGroup",
    "ArmWorld",
    "Attractor",
    "Callback",
    "ConfigError",
    "DataError",
    "DivergenceError",
    "Intentions",
    "Likelihood",
    "LinearActionMap",
    "TorqueActionMap",
    "ObjectSpec",
    "Plant",
    "Precision",
    "Prior",
    "Constraint",
    "Recorder",
    "RolloutResult",
    "Sensor",
    "SensorMap",
    "StepOutput",
    "Task",
    "TaskConfig",
    "Unit",
    "gaussian_energy",
    "generalized_prediction",
    "get_task",
    "list_tasks",
    "planar_forward_kinematics",
    "register_task",
    "rollout",
    "shift",
]
