"""The agent: units whose summed free energy is descended by one autograd call a step."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import torch
from torch import nn

from .action import ActionMap
from .buffers import ResizableBuffers
from .compiled import CompiledUpdate
from .energy import SummedEnergy
from .errors import DivergenceError, check_tensor
from .integrators import Integrator, get_integrator
from .sensors import SensorMap
from .unit import Beliefs, Unit, input_label
from .update import Inputs, StepSizes, Update, UpdateFunction, finite_flags, flat_arguments, leaves

__all__ = ["Agent", "StepOutput", "Update", "Inputs"]


def categorical(agent) -> dict[str, torch.Tensor]:
    """``agent.categorical()`` ``{name: (B, K)}`` (the hybrid causes and levels' ``v``, a discrete model's posteriors)
    for an agent that has the method, else ``{}``: what the :class:`~pcaif.Recorder` and the TensorBoard sink log of it."""
    method = getattr(agent, "categorical", None)
    return method() if callable(method) else {}


def _non_finite_unit(beliefs: Beliefs) -> str | None:
    """The first unit whose beliefs hold NaN/Inf, or ``None``."""
    for name, (mu_x, mu_v) in beliefs.items():
        if not torch.isfinite(mu_x).all() or (mu_v is not None and not torch.isfinite(mu_v).all()):
            return name
    return None


class StepOutput(NamedTuple):
    free_energy: torch.Tensor  #: ``(B,)`` total free energy before the update
    terms: dict[str, torch.Tensor]  #: ``{"unit/term": (B,)}``
    action: torch.Tensor | None  #: ``(B, A)`` motor command after the update


class Agent(ResizableBuffers):
    r"""A set of units descending one free energy ``F = Σ_units Σ_terms E``.

    One :meth:`step` takes a single ``torch.autograd.grad`` of ``Σ_b F_b`` with respect to every belief
    and to the proprioceptive observation, then updates

    * states (``eq:hidden_update``): ``μ̃ₓ ← μ̃ₓ + Δt (D μ̃ₓ − ∂F/∂μ̃ₓ)``;
    * causes (``eq:v_update``): ``μ̃ᵥ ← μ̃ᵥ + Δt (D μ̃ᵥ − r ∂F/∂μ̃ᵥ)``, i.e. ``μᵥ ← μᵥ − r Δt ∂F/∂μᵥ``
      for a single order (``r`` is the unit's ``cause_rate``, 1 by default: it scales the gradient, not
      the path's own motion ``D μ̃ᵥ``);
    * action (``eq:motor``): ``a ← a − Δt_a (∂õ_p/∂a)ᵀ ∂F/∂õ_p`` through the :class:`ActionMap`.

    Batch elements never interact: ``F`` is a sum of per-agent terms, so every gradient is per agent.
    The update is one pure function, :class:`~pcaif.core.update.UpdateFunction`, run eagerly or traced
    and compiled (:meth:`compile_update`).

    Args:
        units: the units; their names must be unique.
        dt: the time between plant steps, over which beliefs and action are integrated.
        sensors: maps the plant's observation dict to the units' inputs.
        action_map: the reflex arc; ``None`` for a purely perceptual agent.
        dt_action: ``Δt_a`` (defaults to ``dt``).
        substeps: Euler steps per plant step (each of ``dt / substeps`` and ``dt_action / substeps``, on
            the same observations). More substeps keep stiff models (high precisions) stable at the same
            plant rate, at ``substeps`` times the cost; 1 is the paper's one update per observation.
        integrator: how each of those steps is taken: ``"euler"`` (the paper's explicit step) or
            ``"implicit"`` (linearly implicit, stable for stiff models in one step), a name of
            :data:`~pcaif.core.integrators.INTEGRATORS`, or an :class:`~pcaif.core.integrators.Integrator`.
    """

    _resizable = ("action",)

    def __init__(
        self,
        units: Sequence[Unit],
        *,
        dt: float,
        sensors: SensorMap | None = None,
        action_map: ActionMap | None = None,
        dt_action: float | None = None,
        substeps: int = 1,
        integrator: str | Integrator = "euler",
    ):
        super().__init__()
        if not units:
            raise ValueError("agent: needs at least one unit, got none")
        names = [u.name for u in units]
        if len(set(names)) != len(names):
            raise ValueError(f"agent: unit names must be unique, got {names}")
        if not all(step > 0 and math.isfinite(step) for step in (dt, dt if dt_action is None else dt_action)):
            raise ValueError(f"agent: dt and dt_action must be finite and > 0, got {dt}, {dt_action}")
        self.units = nn.ModuleDict({u.name: u for u in units})
        if len({u.batch_size for u in units}) > 1:
            raise ValueError(f"agent: units have different batch sizes {[u.batch_size for u in units]}")
        self.dt = dt
        self.dt_action = dt if dt_action is None else dt_action
        self.substeps = substeps
        self.integrator = get_integrator(integrator)
        self.sensors = sensors if sensors is not None else SensorMap([])
        self.action_map = action_map
        if action_map is not None and action_map.unit not in self.units:
            raise ValueError(f"agent: action map refers to unknown unit '{action_map.unit}'")
        self.register_buffer("action", None)
        self.register_buffer("t", torch.zeros((), dtype=torch.long))
        self._compiled = None
        self._summed_energy = SummedEnergy()

        self._reset_action()

    @property
    def batch_size(self) -> int:
        return next(iter(self.units.values())).batch_size

    @property
    def substeps(self) -> int:
        """Euler steps per plant step (see the class docstring)."""
        return self._substeps

    @substeps.setter
    def substeps(self, value: int) -> None:
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"agent: substeps must be an integer >= 1, got {value!r}")
        self._substeps = value

    def reset(self, batch_size: int | None = None) -> None:
        """Beliefs to their initial values, action to zero, sensors emptied."""
        for unit in self.units.values():  # every unit can take the batch size before any changes
            unit.check_reset(unit.batch_size if batch_size is None else batch_size)
        for unit in self.units.values():
            unit.reset(batch_size)
        self.sensors.reset()
        self.t.zero_()
        self._reset_action()

    def _reset_action(self) -> None:
        if self.action_map is not None:
            ref = next(iter(self.units.values())).mu_x
            self.action = ref.new_zeros(self.batch_size, self.action_map.action_dim)

    # ------------------------------------------------------------------ beliefs
    def beliefs(self) -> Beliefs:
        """Current beliefs ``{unit: (μ̃ₓ, μ̃ᵥ)}`` (the stored tensors; clone before changing them)."""
        return {name: (u._buffers["mu_x"], u._buffers["mu_v"]) for name, u in self.units.items()}

    def set_beliefs(self, beliefs: Beliefs) -> None:
        """Store ``{unit: (μ̃ₓ, μ̃ᵥ or None)}`` (detached); ``None`` keeps a unit's causes.

        Raises:
            ValueError: an unknown unit, a tensor whose shape (batch included), dtype or device differs from
                the stored beliefs', or NaN/Inf; raised before anything is stored.
        """
        for name, pair in beliefs.items():
            if name not in self.units:
                raise ValueError(f"set_beliefs: unknown unit '{name}' (units: {sorted(self.units)})")
            for what, new, old in zip(("mu_x", "mu_v"), pair, (self.units[name].mu_x, self.units[name].mu_v), strict=True):
                if new is None:
                    continue
                if old is None or tuple(new.shape) != tuple(old.shape):
                    expected = None if old is None else tuple(old.shape)
                    raise ValueError(f"set_beliefs: unit '{name}' {what} has shape {tuple(new.shape)}, expected {expected}")
                check_tensor(f"set_beliefs: unit '{name}' {what}", new)
                if new.dtype != old.dtype or new.device != old.device:
                    raise ValueError(
                        f"set_beliefs: unit '{name}' {what} is {new.dtype} on {new.device}, the beliefs are {old.dtype} on {old.device}"
                    )
        self._store_beliefs(beliefs)

    def _store_beliefs(self, beliefs: Beliefs) -> None:
        for name, (mu_x, mu_v) in beliefs.items():
            buffers = self.units[name]._buffers  # beliefs are buffers: stored without nn.Module.__setattr__'s search
            buffers["mu_x"] = mu_x.detach()
            if mu_v is not None:
                buffers["mu_v"] = mu_v.detach()

    # ------------------------------------------------------------------ energy
    def energy_terms(self, inputs: Inputs, beliefs: Beliefs | None = None) -> dict[str, torch.Tensor]:
        """``{"unit/term": (B,)}`` at ``beliefs`` (default: the current ones)."""
        return self.free_energy(inputs, beliefs)[1]

    def free_energy(self, inputs: Inputs, beliefs: Beliefs | None = None) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Total ``F (B,)`` and its terms. Differentiable in beliefs and in learnable parameters.

        Every unit's :meth:`~pcaif.Unit.errors`, weighted and summed together (:class:`~pcaif.core.energy.SummedEnergy`).
        """
        beliefs = self.beliefs() if beliefs is None else beliefs
        unknown = set(inputs) - set(self.units)
        if unknown:
            raise ValueError(f"agent: inputs for unknown units {sorted(unknown)} (units: {sorted(self.units)})")
        names, errors = [], []
        for name, unit in self.units.items():
            mu_x, mu_v = beliefs[name]
            for term, error in unit.errors(mu_x, mu_v, inputs.get(name, {}), beliefs).items():
                names.append(f"{name}/{term}")
                errors.append(error)
        free_energy, energies = self._summed_energy(errors)
        return free_energy, dict(zip(names, energies.unbind(1), strict=True))

    def check_inputs(self, inputs: Inputs) -> None:
        """Batch sizes of every input; unknown units are reported by :meth:`energy_terms`, NaN/Inf by :meth:`step`."""
        for name, unit_inputs in inputs.items():
            if name in self.units:
                self.units[name].check_inputs(unit_inputs)

    # ------------------------------------------------------------------ update
    def update_function(self) -> UpdateFunction:
        """The pure update of one plant step, over this agent's :meth:`free_energy`, cause rates and action map.

        It reads the agent's parameters and buffers, and changes nothing; call it with
        ``(beliefs, inputs, action, agent.step_sizes())``.
        """
        rates = {name: unit.cause_rate for name, unit in self.units.items() if unit.cause_shape is not None}
        return UpdateFunction(self.free_energy, rates, self.action_map, self.integrator)

    def step_sizes(self) -> StepSizes:
        """``(dt, dt_action, substeps)`` now."""
        return StepSizes(self.dt, self.dt_action, self.substeps)

    def update(self, inputs: Inputs, beliefs: Beliefs | None = None, action: torch.Tensor | None = None) -> Update:
        """One plant step's inference and action update as a function of ``(beliefs, inputs, action)``.

        ``eq:hidden_update``, ``eq:v_update`` and ``eq:motor`` (see the class docstring), with
        ``substeps`` Euler steps on the same inputs.

        Args:
            inputs: ``{unit: {modality: o (B, Ko, *O)}}`` (and ``eta_x``/``eta_v`` priors read from the inputs).
            beliefs: ``{unit: (μ̃ₓ (B, K, *S), μ̃ᵥ (B, Kv, *C) or None)}``; default the stored ones.
            action: ``(B, A)``; default the stored one.

        Returns:
            an :class:`Update` ``(beliefs, action, free_energy, terms)``, the energies of the last substep
            (evaluated before its update); nothing stored in the agent is changed.
        """
        beliefs = self.beliefs() if beliefs is None else beliefs
        action = self.action if action is None else action
        if self._compiled is not None:
            return self._compiled(beliefs, inputs, action, self.step_sizes())
        return self.update_function()(beliefs, inputs, action, self.step_sizes())

    def compile_update(self, options: dict | None = None, *, inductor: bool = True) -> Agent:
        """Use a traced and compiled :meth:`update` from now on (:class:`~pcaif.core.compiled.CompiledUpdate`).

        The same function as the eager path (:meth:`update_function`), with the ``substeps`` Euler steps
        of one plant step unrolled, traced into one graph of tensor ops, forward and gradient, and
        compiled to C++ by inductor. The first call pays the compilation (10–30 s); afterwards an update
        costs tens of microseconds at batch 1. The trace fixes the agent's structure and Python settings,
        and tensors that are neither parameters nor buffers (captured by a lambda); parameters, buffers,
        beliefs and inputs stay live, and a new shape, dtype, device, ``dt``, ``dt_action`` or ``substeps``
        traces again. After changing another Python setting, call this again. An update that cannot be
        traced or compiled (the implicit integrator, Python reading a tensor's value) runs eagerly after
        one warning that names the reason.

        Args:
            options: inductor options, over :data:`~pcaif.core.compiled.INDUCTOR_OPTIONS`.
            inductor: ``False`` runs the traced graph op by op, uncompiled (debugging, tests of the trace).

        Returns:
            ``self``.
        """
        self._compiled = CompiledUpdate(self.update_function(), self, options, inductor)
        return self

    def step(self, obs: Mapping[str, torch.Tensor] | None = None, inputs: Inputs | None = None) -> StepOutput:
        """Read the plant's observations ``obs`` (through the sensors) and/or explicit ``inputs``, infer and act.

        The update (:meth:`update` at the stored beliefs and action) is checked once for finiteness
        (:func:`~pcaif.core.update.finite_flags`: computed by the compiled graph, or after the eager update),
        then by :meth:`_check_update`, and only then stored.

        Args:
            obs: the plant's observations ``{key: (B, *O)}``, read by the sensors.
            inputs: ``{unit: {key: (B, …)}}``, added to (and over) what the sensors give.

        Raises:
            ValueError: bad input (shape, NaN/Inf, missing modality); the agent is unchanged.
            DivergenceError: the update produced NaN/Inf; the agent is unchanged.
        """
        sensed, pending = self.sensors.read(obs) if obs is not None else ({}, [])
        self.check_inputs(sensed)
        self.check_inputs(inputs or {})
        for name, extra in (inputs or {}).items():
            sensed.setdefault(name, {}).update(extra)
        beliefs, action, sizes = self.beliefs(), self.action, self.step_sizes()
        if self._compiled is not None:
            update, given_finite, new_finite = self._compiled.checked(beliefs, sensed, action, sizes)
        else:
            update = self.update_function()(beliefs, sensed, action, sizes)
            new = flat_arguments(update.beliefs, {}, update.action)[0]
            given_finite, new_finite = finite_flags(flat_arguments(beliefs, sensed, action)[0], new).tolist()
        if not given_finite:
            self._raise_non_finite_given(obs, inputs, sensed)
        if not new_finite:
            self._raise_divergence(update)
        self._check_update(update)
        self._store_beliefs(update.beliefs)
        if update.action is not None:
            self._buffers["action"] = update.action  # a buffer, stored as set_beliefs stores the beliefs
        self.sensors.commit(pending)
        self.t += 1
        return StepOutput(update.free_energy, update.terms, self.action)

    def _check_update(self, update: Update) -> None:
        """Called by :meth:`step` on a finite update before any state changes; a subclass raises here to
        refuse it (the agent is then unchanged)."""

    def _raise_non_finite_given(self, obs, inputs: Inputs | None, sensed: Inputs) -> None:
        """Raise the error that names the first NaN/Inf a step was given: an observation the sensors read,
        an explicit input, a sensed input, the stored beliefs or the stored action."""
        if obs is not None:
            for key in self.sensors.sources:
                check_tensor(f"observation '{key}'", obs[key])
        for given in (inputs or {}, sensed):
            for name, values in given.items():
                for key, value in values.items():
                    check_tensor(input_label(name, key), value)
        name = _non_finite_unit(self.beliefs())
        if name is not None:
            raise DivergenceError(f"unit '{name}': the stored beliefs contain NaN/Inf (set by hand?)")
        raise DivergenceError(f"the stored action contains NaN/Inf at step {int(self.t)}")

    def _raise_divergence(self, update: Update) -> None:
        """Raise :class:`DivergenceError` naming the first unit whose new beliefs, or else the action, hold NaN/Inf."""
        name = _non_finite_unit(update.beliefs)
        if name is not None:
            raise DivergenceError(
                f"unit '{name}': belief update at step {int(self.t)} produced NaN/Inf; the integration "
                f"is unstable at dt={self.dt} with {self.substeps} substep(s): try a smaller dt, more substeps, "
                "the implicit integrator (integrator.method=implicit) or smaller precisions"
            )
        raise DivergenceError(f"action produced NaN/Inf at step {int(self.t)}: try a smaller dt_action (now {self.dt_action})")

    # ------------------------------------------------------------------ inspection
    def gradient_components(self, inputs: Inputs) -> dict[str, dict[str, tuple]]:
        """``{"unit/term": {unit: (∂E/∂μ̃ₓ, ∂E/∂μ̃ᵥ)}}`` at the current beliefs, one autograd call a term.

        For plots of what drives an update (``fig:example_reaching`` b); not used by :meth:`step`.
        """
        wrt_beliefs = leaves(self.beliefs())
        wrt_names = [(n, i) for n, pair in wrt_beliefs.items() for i, t in enumerate(pair) if t is not None]
        wrt = [wrt_beliefs[n][i] for n, i in wrt_names]
        out = {}
        with torch.enable_grad():
            terms = self.energy_terms(inputs, wrt_beliefs)
            for key, value in terms.items():
                grads = torch.autograd.grad(value.sum(), wrt, allow_unused=True, retain_graph=True)
                per_unit: dict[str, list] = {n: [None, None] for n in wrt_beliefs}
                for (n, i), g in zip(wrt_names, grads, strict=True):
                    per_unit[n][i] = torch.zeros_like(wrt_beliefs[n][i]) if g is None else g
                out[key] = {n: tuple(v) for n, v in per_unit.items()}
        return out
