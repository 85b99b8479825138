"""The agent's update as one pure function of ``(beliefs, inputs, action)``, used by the eager and the compiled path."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import NamedTuple

import torch

from .action import ActionMap
from .integrators import Integrator, get_integrator
from .unit import Beliefs, flatten_beliefs, unflatten_beliefs

__all__ = ["Energy", "Inputs", "StepSizes", "Update", "UpdateFunction", "finite_flags", "flat_arguments", "leaves"]

#: ``{unit name: {modality or 'eta_x'/'eta_v': tensor}}``
Inputs = Mapping[str, Mapping[str, torch.Tensor]]

#: ``energy(inputs, beliefs) -> (F (B,), {"unit/term": (B,)})``: the summed free energy and its terms
Energy = Callable[[Inputs, Beliefs], tuple[torch.Tensor, dict[str, torch.Tensor]]]


class Update(NamedTuple):
    """One plant step's update; the agent it came from is not changed."""

    beliefs: Beliefs  #: ``{unit: (μ̃ₓ (B, K, *S), μ̃ᵥ (B, Kv, *C) or None)}`` after the update
    action: torch.Tensor | None  #: ``(B, A)`` after the update; ``None`` without an action map
    free_energy: torch.Tensor  #: ``(B,)`` at the last substep, before its update
    terms: dict[str, torch.Tensor]  #: ``{"unit/term": (B,)}`` at the last substep, before its update


class StepSizes(NamedTuple):
    """The Python numbers that fix the integration of one plant step (a compiled update is traced per value)."""

    dt: float  #: ``Δt``, the time between plant steps
    dt_action: float  #: ``Δt_a``, the action's step over one plant step
    substeps: int  #: integrator steps per plant step, each of ``dt / substeps`` and ``dt_action / substeps``


def leaves(beliefs: Beliefs) -> Beliefs:
    """Detached copies of the beliefs that require grad: the leaves of one substep's graph."""
    return {n: (x.detach().requires_grad_(), None if v is None else v.detach().requires_grad_()) for n, (x, v) in beliefs.items()}


def flat_arguments(
    beliefs: Beliefs, inputs: Inputs, action: torch.Tensor | None
) -> tuple[list[torch.Tensor], tuple[tuple[str, bool], ...]]:
    """The tensors of an update's arguments in one order, and the beliefs' structure.

    Returns:
        ``(tensors, structure)``: the beliefs (as :func:`~pcaif.core.unit.flatten_beliefs`), every input
        (unit by unit, key by key) and the action when there is one; ``structure`` as ``flatten_beliefs``.
    """
    flat, structure = flatten_beliefs(beliefs)
    for values in inputs.values():
        flat.extend(values.values())
    if action is not None:
        flat.append(action)
    return flat, structure


def finite_flags(given: Sequence[torch.Tensor], new: Sequence[torch.Tensor]) -> torch.Tensor:
    """``(2,)`` bool: whether every tensor of ``given`` (an update's arguments) is finite, and whether
    every tensor of ``new`` (the new beliefs and action) is.

    The one finiteness check of a step: the compiled graph returns it as an output, the eager step
    computes it after the update; either way it is read once, and :meth:`~pcaif.Agent.step` raises from it.
    Each list is checked in three tensor ops (``isfinite(cat(…)).all()``), not two a tensor. (A sum of ``0·x``
    would be as cheap, but a compiler may fold ``0·x`` to 0 and lose the check.)
    """
    device = next((t.device for t in (*given, *new)), None)
    return torch.stack([_all_finite(given, device), _all_finite(new, device)])


def _all_finite(tensors: Sequence[torch.Tensor], device) -> torch.Tensor:
    """``()`` bool: every entry of every tensor of ``tensors`` is finite (``True`` for none)."""
    if not tensors:
        return torch.ones((), dtype=torch.bool, device=device)
    return torch.isfinite(torch.cat([t.reshape(-1) for t in tensors])).all()


class UpdateFunction:
    r"""One plant step of gradient descent on the free energy, a pure function of ``(beliefs, inputs, action)``.

    Each of the ``substeps`` steps, on the same ``inputs``, takes one ``torch.autograd.grad`` of ``Σ_b F_b``
    with respect to every belief and the proprioceptive observation ``õ_p``, and (with ``δ = dt / substeps``,
    ``δ_a = dt_action / substeps``) moves the beliefs along

    * states (``eq:hidden_update``): ``dμ̃ₓ/dt = D μ̃ₓ − ∂F/∂μ̃ₓ``;
    * causes (``eq:v_update``): ``dμ̃ᵥ/dt = D μ̃ᵥ − r ∂F/∂μ̃ᵥ``, ``r`` the unit's ``cause_rate``;

    by one step ``δ`` of the ``integrator`` (:mod:`~pcaif.core.integrators`; ``"euler"``, the paper's
    ``μ̃ ← μ̃ + δ (D μ̃ − R ∂F/∂μ̃)``, by default), and the action by the explicit step

    * action (``eq:motor``): ``a ← a − δ_a (∂õ_p/∂a)ᵀ ∂F/∂õ_p`` through the :class:`~pcaif.ActionMap`
      (:meth:`~pcaif.ActionMap.update`, clipped to its limits; a torque map recomputes the command instead).

    Nothing it is given is changed; the results are detached. The eager path calls it directly, the
    compiled path traces it with ``make_fx`` (the autograd call becomes part of the graph).

    Args:
        energy: ``energy(inputs, beliefs) -> (F (B,), terms)``, differentiable in the beliefs and inputs.
        cause_rates: ``{unit: r}`` for every unit with causes (a missing unit has ``r = 1``).
        action_map: the reflex arc; ``None`` for a purely perceptual agent (no action is returned).
        integrator: a name of :data:`~pcaif.core.integrators.INTEGRATORS` or an
            :class:`~pcaif.core.integrators.Integrator`.

    Raises:
        ValueError: an unknown integrator name.
    """

    def __init__(
        self,
        energy: Energy,
        cause_rates: Mapping[str, float],
        action_map: ActionMap | None = None,
        integrator: str | Integrator = "euler",
    ):
        self.energy = energy
        self.cause_rates = dict(cause_rates)
        self.action_map = action_map
        self.integrator = get_integrator(integrator)

    def __call__(self, beliefs: Beliefs, inputs: Inputs, action: torch.Tensor | None, sizes: StepSizes) -> Update:
        """The :class:`Update` of one plant step.

        Args:
            beliefs: ``{unit: (μ̃ₓ (B, K, *S), μ̃ᵥ (B, Kv, *C) or None)}``.
            inputs: ``{unit: {modality: o (B, Ko, *O)}}`` (and ``eta_x``/``eta_v`` priors), fixed over the substeps.
            action: ``(B, A)``, or ``None`` without an action map.
            sizes: ``dt``, ``dt_action`` and ``substeps``.

        Returns:
            the new beliefs and action, and ``F`` and its terms at the last substep, before its update.

        Raises:
            ValueError: ``substeps < 1``, the action map's observation is missing from ``inputs``, or
                what the energy raises (a missing or misshapen input).
        """
        if sizes.substeps < 1:
            raise ValueError(f"update: substeps must be >= 1, got {sizes.substeps}")
        dt, dt_action = sizes.dt / sizes.substeps, sizes.dt_action / sizes.substeps
        for _ in range(sizes.substeps):
            out = self._substep(beliefs, inputs, action, dt, dt_action)
            beliefs, action = out.beliefs, action if out.action is None else out.action
        return out

    def _substep(self, beliefs: Beliefs, inputs: Inputs, action, dt: float, dt_action: float) -> Update:
        wrt_beliefs = leaves(beliefs)
        obs_p = self._proprio_obs(inputs)
        obs_p = None if obs_p is None else obs_p.detach().requires_grad_()
        wrt, structure = flatten_beliefs(wrt_beliefs)
        rates = [r for name, has_v in structure for r in ([1.0, self.cause_rates.get(name, 1.0)] if has_v else [1.0])]
        with torch.enable_grad():
            free_energy, terms = self.energy(self._with_proprio_obs(inputs, obs_p), wrt_beliefs)
            new, other_grads = self.integrator.step(free_energy, wrt, rates, [] if obs_p is None else [obs_p], dt)
        new_beliefs = unflatten_beliefs(iter(new), structure)
        new_action = None
        if obs_p is not None:
            grad_o = other_grads[0]
            grad_o = torch.zeros_like(obs_p) if grad_o is None else grad_o
            new_action = self.action_map.update(action, grad_o, dt_action, new_beliefs).detach()
        return Update(new_beliefs, new_action, free_energy.detach(), {k: v.detach() for k, v in terms.items()})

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
