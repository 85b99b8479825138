"""Typed settings: each component owns a small dataclass of its defaults and checks it.

A :class:`Settings` dataclass may hold other settings as fields, so a task's config is a tree of its
components' settings (:mod:`pcaif.config` merges YAML files and ``--set`` overrides into it).
:meth:`Settings.validate` checks every node of the tree and names the offending field by its dotted path.
"""

from __future__ import annotations

import dataclasses
import math

from .integrators import INTEGRATORS, Integrator, LinearlyImplicitEuler

__all__ = ["ConfigError", "IntegratorSettings", "Settings"]


class ConfigError(ValueError):
    """A config key or value is not valid."""


@dataclasses.dataclass
class Settings:
    """Base of every settings dataclass. Subclasses override :meth:`check` for their own fields."""

    def check(self) -> None:
        """Raise :class:`ConfigError` whose message starts with the offending field's name."""

    def validate(self) -> None:
        """:meth:`check` every nested settings field (errors prefixed with its name), then this one."""
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if isinstance(value, Settings):
                try:
                    value.validate()
                except ConfigError as err:
                    raise ConfigError(f"{field.name}.{err}") from None
        self.check()

    def require_positive(self, *names: str) -> None:
        """Raise unless every named field is finite and > 0."""
        for name in names:
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ConfigError(f"{name} must be finite and > 0, got {value}")

    def require_nonnegative(self, *names: str) -> None:
        """Raise unless every named field is finite and >= 0."""
        for name in names:
            value = getattr(self, name)
            if not (value >= 0 and math.isfinite(value)):
                raise ConfigError(f"{name} must be finite and >= 0, got {value}")

    def require_probability(self, *names: str) -> None:
        """Raise unless every named field is a probability in ``(0, 1]``."""
        for name in names:
            if not 0 < getattr(self, name) <= 1:
                raise ConfigError(f"{name} must be in (0, 1], got {getattr(self, name)}")

    def require_noise(self, *names: str) -> None:
        """Raise unless every named field is a probability mass in ``[0, 1)`` (a noise spread over other outcomes)."""
        for name in names:
            if not 0 <= getattr(self, name) < 1:
                raise ConfigError(f"{name} must be in [0, 1), got {getattr(self, name)}")

    def require_length(self, length: int, *names: str) -> None:
        """Raise unless every named list field has ``length`` entries."""
        for name in names:
            if len(getattr(self, name)) != length:
                raise ConfigError(f"{name} must have {length} entries, got {getattr(self, name)}")

    def require_at_least(self, minimum: int, *names: str) -> None:
        """Raise unless every named field is an integer >= ``minimum``."""
        for name in names:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
                raise ConfigError(f"{name} must be an integer >= {minimum}, got {value!r}")


@dataclasses.dataclass
class IntegratorSettings(Settings):
    """How an :class:`~pcaif.Agent` integrates its beliefs (``eq:hidden_update``).

    Attributes:
        dt: belief update step, and the plant's time step.
        substeps: integrator steps per plant step, each of ``dt / substeps``, for stiff models; 0: as many as
            the energy's curvature asks, chosen by the agent's builder (the IE arm:
            :func:`~pcaif.bodies.curvature_substeps`).
        method: how each step is taken, a name of :data:`~pcaif.core.integrators.INTEGRATORS`: ``"euler"``
            (the paper's explicit step), ``"implicit"`` (linearly implicit: stiff models in one step) or
            ``"exponential"`` (the linearised flow's exact step: stiff models in one step, moving paths unslowed).
        hessian_every: with ``"implicit"`` or ``"exponential"``, the steps between two computations of the Hessian (1: every
            step, a pure update; see :class:`~pcaif.core.integrators.LinearlyImplicitEuler`).

    The action's step ``dt_action`` belongs to the reflex arc (:class:`pcaif.bodies.ProprioSettings`).
    """

    dt: float = 0.3
    substeps: int = 1
    method: str = "euler"
    hessian_every: int = 1

    def check(self) -> None:
        self.require_positive("dt")
        self.require_at_least(0, "substeps")
        self.require_at_least(1, "hessian_every")
        if self.method not in INTEGRATORS:
            raise ConfigError(f"method must be one of {sorted(INTEGRATORS)}, got {self.method!r}")
        if self.hessian_every != 1 and not issubclass(INTEGRATORS[self.method], LinearlyImplicitEuler):
            raise ConfigError(
                f"hessian_every applies to methods 'exponential' and 'implicit' only, got {self.hessian_every} with {self.method!r}"
            )

    def make_integrator(self) -> Integrator:
        """The integrator named by :attr:`method`, for ``Agent(integrator=...)``."""
        cls = INTEGRATORS[self.method]
        return cls(self.hessian_every) if issubclass(cls, LinearlyImplicitEuler) else cls()
