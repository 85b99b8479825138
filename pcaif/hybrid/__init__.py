r"""Hybrid units (Chapter 4.1, ``fig:hybrid``): categorical hidden causes over intentions, chosen by Bayesian model reduction.

* :class:`CategoricalCause`: ``v ~ Cat(H_v)`` (``eq:pref_v``), compared with evidence every window
  (``eq:disc_v``); the hooks for a discrete model (:meth:`~CategoricalCause.set_prior`,
  :attr:`~CategoricalCause.last_evidence`).
* :class:`HybridUnit`: the reduced priors ``f_m = i_m(x) − x`` of a unit's intentions (``eq:red_dyn``) and
  their log-evidence ``L_m`` (``eq:log_ev``).
* :class:`HybridAgent`: an :class:`~pcaif.Agent` that accumulates ``l = ∫ L dt`` and runs the comparison.
* :func:`reduced_log_evidence`, :func:`model_comparison`, :func:`combine_evidence`: the pure functions.
* :func:`with_stay`: add ``i_stay(x) = x``.
* :class:`HybridLevel`, :class:`HybridLevels`: categorical causes on parts of any units (the levels of an IE
  hierarchy, per entity), their reduced log-evidences in one batched call over a level axis.
* :class:`HybridInterface`: one factorised discrete model over many hybrid levels, each through its own
  ``A⁽ⁱ⁾``; every level's evidence enters the discrete posterior once per discrete step.
"""

from .agent import HybridAgent, WindowListener
from .cause import CategoricalCause
from .intentions import posture_intentions, stay_intention, with_stay
from .interface import NO_PLAN, HybridInterface
from .levels import HybridLevel, HybridLevels, LevelDynamics, level_entries, velocity_weights
from .reduction import combine_evidence, model_comparison, reduced_log_evidence, reduced_posterior
from .settings import PlanSettings
from .unit import HybridUnit

__all__ = [
    "NO_PLAN",
    "CategoricalCause",
    "HybridAgent",
    "HybridInterface",
    "HybridLevel",
    "HybridLevels",
    "HybridUnit",
    "LevelDynamics",
    "PlanSettings",
    "WindowListener",
    "combine_evidence",
    "level_entries",
    "model_comparison",
    "posture_intentions",
    "reduced_log_evidence",
    "reduced_posterior",
    "stay_intention",
    "velocity_weights",
    "with_stay",
]
