"""Core of pcaif: precisions, units, the agent, sensors, action maps, intentions."""

from ._jvp import load_jvp_decompositions
from .action import ActionMap, LinearActionMap, TorqueActionMap
from .agent import Agent, StepOutput
from .errors import DataError, DivergenceError
from .generalized import shift, shift_by
from .group import AgentGroup
from .intention import Attractor, Intentions, copy_intentions, follow_intentions
from .precision import Precision, gaussian_energy
from .sensors import Sensor, SensorMap
from .unit import Beliefs, Constraint, Likelihood, Prior, Unit, generalized_prediction
from .update import Inputs, StepSizes, Update, UpdateFunction

load_jvp_decompositions()  # before any unit's jvp: torch warns about its own internals on the first one

__all__ = [
    "ActionMap",
    "Agent",
    "AgentGroup",
    "Attractor",
    "Beliefs",
    "DataError",
    "DivergenceError",
    "Inputs",
    "Intentions",
    "copy_intentions",
    "follow_intentions",
    "Likelihood",
    "LinearActionMap",
    "TorqueActionMap",
    "Precision",
    "Prior",
    "Constraint",
    "Sensor",
    "SensorMap",
    "StepOutput",
    "StepSizes",
    "Unit",
    "Update",
    "UpdateFunction",
    "gaussian_energy",
    "generalized_prediction",
    "shift",
    "shift_by",
]
