"""The agent: units whose summed free energy is descended by one autograd call a step."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import torch
from torch import nn

from .action import ActionMap
from .buffers import ResizableBuffers
from .compiled import CompiledUpdate
from .errors import DivergenceError
from .generalized import shift
from .sensors import SensorMap
from .unit import Beliefs, Unit, flatten_beliefs, unflatten_beliefs

__all__ = ["Agent", "StepOutput", "Update", "Inputs"]

#: ``{unit name: {modality or 'eta_x'/'eta_v': tensor}}``
Inputs = Mapping[str, Mapping[str, torch.Tensor]]


def _leaves(beliefs: Beliefs) -> Beliefs:
    """Detached copies of the beliefs that require grad: the leaves of one step's graph."""
    return {n: (x.detach().requires_grad_(), None if v is None else v.detach().requires_grad_()) for n, (x, v) in beliefs.items()}


def _non_finite_unit(beliefs: Beliefs) -> str | None:
    """The first unit whose beliefs hold NaN/Inf, or ``None``."""
    for name, (mu_x, mu_v) in beliefs.items():
        if not torch.isfinite(mu_x).all() or (mu_v is not None and not torch.isfinite(mu_v).all()):
            return name
    return None


class Update(NamedTuple):
    """What :meth:`Agent.update` returns; nothing in the agent is changed."""

    beliefs: Beliefs  #: ``{unit: (μ̃ₓ, μ̃ᵥ)}`` after the update
    action: torch.Tensor | None  #: ``(B, A)`` after the update
    free_energy: torch.Tensor  #: ``(B,)`` before the update
    terms: dict[str, torch.Tensor]  #: ``{"unit/term": (B,)}`` before the update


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

    Args:
        units: the units; their names must be unique.
        dt: the time between plant steps, over which beliefs and action are integrated.
        sensors: maps the plant's observation dict to the units' inputs.
        action_map: the reflex arc; ``None`` for a purely perceptual agent.
        dt_action: ``Δt_a`` (defaults to ``dt``).
        substeps: Euler steps per plant step (each of ``dt / substeps`` and ``dt_action / substeps``, on
            the same observations). More substeps keep stiff models (high precisions) stable at the same
            plant rate, at ``substeps`` times the cost; 1 is the paper's one update per observation.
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
    ):
        super().__init__()
        names = [u.name for u in units]
        if len(set(names)) != len(names):
            raise ValueError(f"agent: unit names must be unique, got {names}")
        if dt <= 0 or (dt_action is not None and dt_action <= 0):
            raise ValueError(f"agent: dt and dt_action must be > 0, got {dt}, {dt_action}")
        self.units = nn.ModuleDict({u.name: u for u in units})
        if len({u.batch_size for u in units}) > 1:
            raise ValueError(f"agent: units have different batch sizes {[u.batch_size for u in units]}")
        self.dt = dt
        self.dt_action = dt if dt_action is None else dt_action
        self.substeps = substeps
        self.sensors = sensors if sensors is not None else SensorMap([])
        self.action_map = action_map
        if action_map is not None and action_map.unit not in self.units:
            raise ValueError(f"agent: action map refers to unknown unit '{action_map.unit}'")
        self.register_buffer("action", None)
        self.register_buffer("t", torch.zeros((), dtype=torch.long))
        self._compiled = None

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
        for name, (mu_x, mu_v) in beliefs.items():
            buffers = self.units[name]._buffers  # beliefs are buffers: stored without nn.Module.__setattr__'s search
            buffers["mu_x"] = mu_x.detach()
            if mu_v is not None:
                buffers["mu_v"] = mu_v.detach()

    # ------------------------------------------------------------------ energy
    def energy_terms(self, inputs: Inputs, beliefs: Beliefs | None = None) -> dict[str, torch.Tensor]:
        """``{"unit/term": (B,)}`` at ``beliefs`` (default: the current ones)."""
        beliefs = self.beliefs() if beliefs is None else beliefs
        unknown = set(inputs) - set(self.units)
        if unknown:
            raise ValueError(f"agent: inputs for unknown units {sorted(unknown)} (units: {sorted(self.units)})")
        terms = {}
        for name, unit in self.units.items():
            mu_x, mu_v = beliefs[name]
            for term, value in unit.energy_terms(mu_x, mu_v, inputs.get(name, {}), beliefs).items():
                terms[f"{name}/{term}"] = value
        return terms

    def free_energy(self, inputs: Inputs, beliefs: Beliefs | None = None) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """Total ``F (B,)`` and its terms. Differentiable in beliefs and in learnable parameters."""
        terms = self.energy_terms(inputs, beliefs)
        return torch.stack(list(terms.values())).sum(0), terms

    def check_inputs(self, inputs: Inputs, finite: bool = True) -> None:
        """Batch sizes (and finiteness) of every input; unknown units are reported by :meth:`energy_terms`."""
        for name, unit_inputs in inputs.items():
            if name in self.units:
                self.units[name].check_inputs(unit_inputs, finite)

    # ------------------------------------------------------------------ update
    def update(self, inputs: Inputs, beliefs: Beliefs | None = None, action: torch.Tensor | None = None):
        """One plant step's inference and action update as a function of ``(beliefs, inputs, action)``.

        With ``substeps > 1`` the inputs stay fixed while beliefs and action take that many Euler steps.

        Returns:
            an :class:`Update` ``(beliefs, action, free_energy, terms)``, the energies of the last substep
            (evaluated before its update); nothing stored in the agent is changed.
        """
        beliefs = self.beliefs() if beliefs is None else beliefs
        action = self.action if action is None else action
        if self._compiled is not None:
            return self._compiled(beliefs, inputs, action)
        return self._run_substeps(self._eager_update, beliefs, inputs, action)

    def _run_substeps(self, substep, beliefs: Beliefs, inputs: Inputs, action) -> Update:
        for _ in range(self.substeps):
            out = substep(beliefs, inputs, action)
            beliefs, action = out.beliefs, action if out.action is None else out.action
        return out

    def _functional_steps(self, beliefs: Beliefs, inputs: Inputs, action) -> Update:
        return self._run_substeps(self._functional_update, beliefs, inputs, action)

    def compile_update(self, options: dict | None = None, *, inductor: bool = True) -> Agent:
        """Use a traced and compiled :meth:`update` from now on (:class:`~pcaif.core.compiled.CompiledUpdate`).

        The same equations as the eager path (one gradient of the summed free energy), written as a
        pure function of ``(beliefs, inputs, action)`` and differentiated with ``torch.func.grad``; the
        ``substeps`` Euler steps of one plant step are unrolled, traced into one graph of tensor ops and
        compiled to C++ by inductor. The first call pays the compilation (10–30 s); afterwards an update
        costs tens of microseconds at batch 1. The trace fixes the agent's structure and Python settings;
        tensors (beliefs, inputs, parameters, buffers) stay live, and a new shape, dtype, device, ``dt``
        or ``substeps`` traces again. After changing another Python setting, call this again.

        Args:
            options: inductor options, over :data:`~pcaif.core.compiled.INDUCTOR_OPTIONS`.
            inductor: ``False`` runs the traced graph op by op, uncompiled (debugging, tests of the trace).

        Returns:
            ``self``.
        """
        self._compiled = CompiledUpdate(self, options, inductor)
        return self

    def _proprio_obs(self, inputs: Inputs) -> torch.Tensor | None:
        am = self.action_map
        if am is None:
            return None
        if am.modality not in inputs.get(am.unit, {}):
            raise ValueError(f"agent: the action map needs the observation '{am.unit}/{am.modality}', which the step did not get")
        return inputs[am.unit][am.modality]

    def _with_proprio_obs(self, inputs: Inputs, obs_p: torch.Tensor | None) -> dict:
        inputs = {n: dict(d) for n, d in inputs.items()}
        if obs_p is not None:
            inputs[self.action_map.unit][self.action_map.modality] = obs_p
        return inputs

    def _eager_update(self, beliefs: Beliefs, inputs: Inputs, action):
        leaves = _leaves(beliefs)
        obs_p = self._proprio_obs(inputs)
        obs_p = None if obs_p is None else obs_p.detach().requires_grad_()
        with torch.enable_grad():
            free_energy, terms = self.free_energy(self._with_proprio_obs(inputs, obs_p), leaves)
            wrt = [t for pair in leaves.values() for t in pair if t is not None]
            wrt += [obs_p] if obs_p is not None else []
            grads = list(torch.autograd.grad(free_energy.sum(), wrt, allow_unused=True))
        return self._integrate(leaves, grads, obs_p, action, free_energy, terms)

    def _functional_update(self, beliefs: Beliefs, inputs: Inputs, action):
        flat, structure = flatten_beliefs(beliefs)

        def total(flat, obs_p):
            rebuilt = unflatten_beliefs(iter(flat), structure)
            free_energy, terms = self.free_energy(self._with_proprio_obs(inputs, obs_p), rebuilt)
            return free_energy.sum(), (free_energy, terms)

        obs_p = self._proprio_obs(inputs)
        argnums = (0,) if obs_p is None else (0, 1)
        grads, (free_energy, terms) = torch.func.grad(total, argnums=argnums, has_aux=True)(flat, obs_p)
        grads = list(grads[0]) + list(grads[1:])
        return self._integrate(beliefs, grads, obs_p, action, free_energy, terms)

    def _integrate(self, beliefs: Beliefs, grads: list, obs_p, action, free_energy, terms):
        dt, dt_action = self.dt / self.substeps, self.dt_action / self.substeps
        new_beliefs = {}
        for name, (mu_x, mu_v) in beliefs.items():
            new_x = self._descend(mu_x, grads.pop(0), dt)
            new_v = None if mu_v is None else self._descend(mu_v, grads.pop(0), dt, self.units[name].cause_rate)
            new_beliefs[name] = (new_x, new_v)
        new_action = None
        if obs_p is not None:
            grad_o = grads.pop(0)
            grad_o = torch.zeros_like(obs_p) if grad_o is None else grad_o
            new_action = action - dt_action * self.action_map.vjp(action, grad_o)
        return Update(new_beliefs, new_action, free_energy.detach(), {k: v.detach() for k, v in terms.items()})

    @staticmethod
    def _descend(mu: torch.Tensor, grad: torch.Tensor | None, dt: float, rate: float = 1.0) -> torch.Tensor:
        grad = torch.zeros_like(mu) if grad is None else grad
        return (mu + dt * (shift(mu) - rate * grad)).detach()

    def step(self, obs: Mapping[str, torch.Tensor] | None = None, inputs: Inputs | None = None) -> StepOutput:
        """Read the plant's observations ``obs`` (through the sensors) and/or explicit ``inputs``, infer and act.

        Raises:
            ValueError: bad input (shape, NaN/Inf, missing modality); the agent is unchanged.
            DivergenceError: the update produced NaN/Inf; the agent is unchanged.
        """
        compiled = self._compiled is not None  # the compiled graph tells whether its inputs are finite
        sensed, pending = self.sensors.read(obs, finite=not compiled) if obs is not None else ({}, [])
        self.check_inputs(sensed, finite=False)  # the sensors checked the plant's values
        self.check_inputs(inputs or {}, finite=not compiled)
        for name, extra in (inputs or {}).items():
            sensed.setdefault(name, {}).update(extra)
        finite = None
        if compiled:
            update, inputs_finite, finite = self._compiled.checked(self.beliefs(), sensed, self.action)
            if not inputs_finite:
                self._raise_non_finite(obs, inputs, sensed)
        else:
            update = self.update(sensed)
        new_beliefs, new_action, free_energy, terms = update
        self._check_finite(new_beliefs, new_action, finite)
        self.set_beliefs(new_beliefs)
        if new_action is not None:
            self._buffers["action"] = new_action  # a buffer, stored as set_beliefs stores the beliefs
        self.sensors.commit(pending)
        self.t += 1
        return StepOutput(free_energy, terms, self.action)

    def _raise_non_finite(self, obs, inputs: Inputs | None, sensed: Inputs) -> None:
        """The eager checks' error for a step whose compiled graph saw a non-finite input."""
        if obs is not None:
            self.sensors.read(obs)
        self.check_inputs(inputs or {})
        self.check_inputs(sensed)
        name = _non_finite_unit(self.beliefs())
        if name is not None:
            raise DivergenceError(f"unit '{name}': the stored beliefs contain NaN/Inf (set by hand?)")
        raise DivergenceError(f"the stored action contains NaN/Inf at step {int(self.t)}")

    def _check_finite(self, beliefs: Beliefs, action: torch.Tensor | None, finite: bool | None = None) -> None:
        """Raise :class:`DivergenceError` if the new beliefs or action hold NaN/Inf; ``finite`` is what the
        compiled graph found (``True``: nothing to check), ``None`` when it is not known."""
        if finite:
            return
        name = _non_finite_unit(beliefs)
        if name is not None:
            raise DivergenceError(
                f"unit '{name}': belief update at step {int(self.t)} produced NaN/Inf; the integration "
                f"is unstable at dt={self.dt} with {self.substeps} substep(s): try a smaller dt, more substeps "
                "or smaller precisions"
            )
        if action is not None and not torch.isfinite(action).all():
            raise DivergenceError(
                f"action produced NaN/Inf at step {int(self.t)}: try a smaller dt_action (now {self.dt_action})"
            )

    # ------------------------------------------------------------------ inspection
    def gradient_components(self, inputs: Inputs) -> dict[str, dict[str, tuple]]:
        """``{"unit/term": {unit: (∂E/∂μ̃ₓ, ∂E/∂μ̃ᵥ)}}`` at the current beliefs, one autograd call a term.

        For plots of what drives an update (``fig:example_reaching`` b); not used by :meth:`step`.
        """
        leaves = _leaves(self.beliefs())
        wrt_names = [(n, i) for n, pair in leaves.items() for i, t in enumerate(pair) if t is not None]
        wrt = [leaves[n][i] for n, i in wrt_names]
        out = {}
        with torch.enable_grad():
            terms = self.energy_terms(inputs, leaves)
            for key, value in terms.items():
                grads = torch.autograd.grad(value.sum(), wrt, allow_unused=True, retain_graph=True)
                per_unit: dict[str, list] = {n: [None, None] for n in leaves}
                for (n, i), g in zip(wrt_names, grads, strict=True):
                    per_unit[n][i] = torch.zeros_like(leaves[n][i]) if g is None else g
                out[key] = {n: tuple(v) for n, v in per_unit.items()}
        return out
