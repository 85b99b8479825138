r"""An agent with hybrid units: continuous inference every step, Bayesian model comparison every window."""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping, Sequence

import torch
from torch import nn

from ..core.agent import Agent, StepOutput
from ..core.unit import Unit
from ..core.update import Inputs, Update
from .cause import CategoricalCause
from .interface import HybridInterface
from .levels import HybridLevels
from .reduction import combine_evidence
from .unit import HybridUnit

__all__ = ["HybridAgent", "WindowListener"]

#: ``listener(cause, log_evidence (B, M))``, called at the end of each window before ``eq:disc_v``; an
#: ``nn.Module`` listener is a submodule of the agent (moved by ``to``, saved in ``state_dict``)
WindowListener = Callable[[CategoricalCause, torch.Tensor], None]


class HybridAgent(Agent):
    r"""An :class:`~pcaif.Agent` whose hybrid units have categorical causes (``fig:hybrid``, ``fig:bmc``).

    Every :meth:`step` is the agent's continuous step (``eq:hidden_update``, ``eq:motor``) with the
    categorical ``v`` of each cause held in its units' ``μ_v`` (so their intentions give the full prior
    ``η'_x = Σ_m v_m f_m``, ``eq:traj_prior``), followed by the three pathways of ``fig:bmc``:

    1. each hybrid unit's reduced log-evidence ``L_m`` (``eq:log_ev``) at the updated beliefs is added to
       its window integral, ``l ← l + Δt L``;
    2. when a cause's window of ``T`` steps is complete, the evidence of all its units is summed
       (:func:`~pcaif.hybrid.combine_evidence`), every listener is called with ``(cause, l)`` (a discrete
       model reads ``l`` there and may call ``cause.set_prior``), and ``v ← σ(ln H_v + l)`` (``eq:disc_v``);
    3. the accumulation starts over and the new ``v`` is written to the units' ``μ_v``.

    With ``levels`` (:class:`~pcaif.hybrid.HybridLevels`: categorical causes on parts of any units, e.g.
    the levels of an IE hierarchy) the same three pathways run for all levels at once: one batched
    ``L`` ``(B, Lv, M)`` a step, ``l ← l + Δt L``, and at the end of each level's window ``v ← σ(ln H + l)``
    (a level without a discrete model then forgets ``l``). With an ``interface``
    (:class:`~pcaif.hybrid.HybridInterface`) a discrete model sets the linked levels' ``H = A⁽ⁱ⁾ s`` before
    the first step and at the end of every period, from their evidence accumulated over the period (see
    :mod:`pcaif.hybrid.interface`); within a period, ``l`` of a linked level keeps accumulating across its
    windows.

    If a listener or the interface raises, the whole step is undone (see :meth:`step`).

    It runs in the library's control loop unchanged: ``pcaif.rollout(agent, plant, steps)``.

    Args:
        units: as for :class:`~pcaif.Agent`.
        hybrids: one :class:`HybridUnit` per hybrid unit (a unit appears at most once).
        causes: the :class:`CategoricalCause` objects the hybrids name; several hybrids may share one.
        levels: hybrid levels over the units (their units' dynamics include ``levels.dynamics(unit)``).
        interface: a discrete model over (some of) the ``levels``.
        listeners: window listeners ``fn(cause, log_evidence)``, called in this order. Those that are
            ``nn.Module``\ s (e.g. a discrete level with its own state) are held in
            :attr:`listener_modules`, so ``to()``, ``state_dict()`` and ``load_state_dict()`` reach them;
            plain callables are allowed too.
        dt, sensors, action_map, dt_action: as for :class:`~pcaif.Agent`.

    Raises:
        ValueError: a hybrid names an unknown unit or cause, a unit has two hybrids, the number of
            intentions differs from the cause's, the levels do not fit the units (:meth:`HybridLevels.check_units`),
            an interface comes without levels or was built for other levels, or the batch sizes differ.
    """

    def __init__(
        self,
        units: Sequence[Unit],
        *,
        hybrids: Sequence[HybridUnit] = (),
        causes: Sequence[CategoricalCause] = (),
        listeners: Sequence[WindowListener] = (),
        levels: HybridLevels | None = None,
        interface: HybridInterface | None = None,
        dt: float,
        **agent_kwargs,
    ):
        super().__init__(units, dt=dt, **agent_kwargs)
        self._check_hybrids(hybrids, causes)
        self._check_levels(levels, interface, causes)
        self.levels, self.interface = levels, interface
        self._pending_levels: torch.Tensor | None = None
        self.hybrids = nn.ModuleDict({h.unit_name: h for h in hybrids})
        self.causes = nn.ModuleDict({c.name: c for c in causes})
        self.listeners = list(listeners)
        self.listener_modules = nn.ModuleList([fn for fn in listeners if isinstance(fn, nn.Module)])
        self._pending: dict[str, torch.Tensor] = {}
        self._write_causes()

    def _check_hybrids(self, hybrids: Sequence[HybridUnit], causes: Sequence[CategoricalCause]) -> None:
        by_name = {c.name: c for c in causes}
        if len(by_name) != len(causes):
            raise ValueError(f"hybrid agent: cause names must be unique, got {[c.name for c in causes]}")
        seen: set[str] = set()
        for h in hybrids:
            if h.unit_name not in self.units or h.unit_name in seen:
                raise ValueError(
                    f"hybrid agent: hybrid for unit '{h.unit_name}' is unknown or repeated (units: {sorted(self.units)})"
                )
            seen.add(h.unit_name)
            cause = by_name.get(h.cause)
            if cause is None:
                raise ValueError(f"hybrid unit '{h.unit_name}': unknown cause '{h.cause}' (causes: {sorted(by_name)})")
            if cause.count != h.count:
                raise ValueError(f"hybrid unit '{h.unit_name}': {h.count} intentions but cause '{cause.name}' has {cause.count}")
        for c in causes:
            if c.batch_size != self.batch_size:
                raise ValueError(f"hybrid agent: cause '{c.name}' has batch size {c.batch_size}, the units {self.batch_size}")

    def _check_levels(
        self, levels: HybridLevels | None, interface: HybridInterface | None, causes: Sequence[CategoricalCause]
    ) -> None:
        if levels is None:
            if interface is not None:
                raise ValueError("hybrid agent: an interface needs the levels it links (levels=...)")
            return
        levels.check_units(self.units)
        if levels.batch_size != self.batch_size:
            raise ValueError(f"hybrid agent: the levels have batch size {levels.batch_size}, the units {self.batch_size}")
        if interface is not None and interface.level_names != levels.names:
            raise ValueError(f"hybrid agent: the interface was built for levels {interface.level_names}, not {levels.names}")
        shared = sorted(set(levels.names) & {c.name for c in causes})
        if shared:
            raise ValueError(f"hybrid agent: {shared} name both a cause and a level; give each categorical belief its own name")

    def categorical(self) -> dict[str, torch.Tensor]:
        """Every categorical belief of the agent, for the :class:`~pcaif.Recorder` and the TensorBoard sink.

        ``{name: (B, K)}``: each cause's and each level's ``v`` under its own name (the probabilities the next
        step's priors are weighted with), and with an interface its discrete posterior ``q(s_τ)`` per factor
        (``<discrete>/state/<factor>``) and the probability of each next control per factor
        (``<discrete>/control/<factor>``, ``Σ_π q(π) [π_{0,f} = u]``), as of the last discrete step. The tensors
        are the agent's own (detached): a later step replaces them rather than changing them in place.
        """
        out = {name: cause.probs.detach() for name, cause in self.causes.items()}
        if self.levels is not None:
            out.update({name: self.levels.probs_of(name).detach() for name in self.levels.names})
        if self.interface is not None:
            out.update(self.interface.posteriors())
        return out

    def members(self, cause: str) -> list[HybridUnit]:
        """The hybrid units that share ``cause``."""
        return [h for h in self.hybrids.values() if h.cause == cause]

    # ------------------------------------------------------------------ state
    def reset(self, batch_size: int | None = None) -> None:
        """As :meth:`Agent.reset`, every cause back to its initial prior with no evidence, and every module
        listener that has a ``reset(batch_size)`` reset."""
        super().reset(batch_size)
        for cause in self.causes.values():
            cause.reset(self.batch_size)
        for h in self.hybrids.values():
            h.reset(self.batch_size)
        if self.levels is not None:
            self.levels.reset(self.batch_size)
        if self.interface is not None:
            self.interface.reset(self.batch_size)
        for listener in self.listener_modules:
            if callable(getattr(listener, "reset", None)):
                listener.reset(self.batch_size)
        self._write_causes()

    def _write_causes(self) -> None:
        """``μ_v ← v`` for every hybrid unit: the categorical causes are held through the window."""
        for h in self.hybrids.values():
            unit = self.units[h.unit_name]
            unit.mu_v = self.causes[h.cause].probs.to(unit.mu_x).unsqueeze(1).clone()  # (B, 1, M)

    # ------------------------------------------------------------------ step
    def _check_update(self, update: Update) -> None:
        """Each hybrid unit's log-evidence ``L_m`` (``eq:log_ev``, ``(B, M)``) at the new beliefs, checked
        before :meth:`Agent.step` stores anything: a non-finite one also leaves the agent unchanged."""
        super()._check_update(update)
        self._pending = {}
        for name, h in self.hybrids.items():
            evidence = h.log_evidence(self.units[name], update.beliefs[name][0], self.causes[h.cause].probs)
            h.check_evidence(evidence, int(self.t))
            self._pending[name] = evidence
        self._pending_levels = None
        if self.levels is not None:
            evidence = self.levels.log_evidence(self.units, update.beliefs)  # (B, Lv, M): every level at once
            self.levels.check_evidence(evidence, int(self.t))
            self._pending_levels = evidence

    def step(self, obs: Mapping[str, torch.Tensor] | None = None, inputs: Inputs | None = None) -> StepOutput:
        """One continuous step, the evidence accumulation and, at a window's end, the model comparison.

        Raises:
            ValueError, DivergenceError: as :meth:`Agent.step`, also for a non-finite log-evidence; the
                agent and its causes are unchanged.
            Exception: whatever a listener or the interface (its ``observe``, the discrete step) raises;
                the whole step is undone (beliefs, action, sensors, ``t``, the evidence, the causes, the
                levels, the interface and every ``nn.Module`` listener are as before the call), so the step
                can be retried. A plain-callable listener must undo its own changes before it raises.
        """
        ending = bool(self.listeners) and any(int(c.step_in_window) + 1 >= c.window for c in self.causes.values())
        itf = self.interface
        starting = itf is not None and not bool(itf.started)
        discrete = itf is not None and (starting or int(itf.step_in_period) + 1 >= itf.period)
        before = self._snapshot() if ending or discrete else None
        try:
            if starting:
                itf.start(self.levels)  # the first discrete step sets the priors the first continuous step uses
            out = super().step(obs, inputs)
            self._after_continuous_step()
        except BaseException:
            if before is not None:
                self._restore(before)
            raise
        return out

    def _after_continuous_step(self) -> None:
        for name, evidence in self._pending.items():
            self.hybrids[name].accumulate(evidence, self.dt)
        self._pending = {}
        for cause in self.causes.values():
            if cause.advance():
                self._end_window(cause)
        self._write_causes()
        if self.levels is not None:
            self._after_levels_step()

    def _after_levels_step(self) -> None:
        """``l ← l + Δt L``; window ends: ``v ← σ(ln H + l)`` (unlinked levels forget ``l``); period end: the discrete step."""
        levels, itf = self.levels, self.interface
        levels.accumulate(self._pending_levels, self.dt)
        self._pending_levels = None
        ended = levels.advance()
        levels.compare(ended)
        linked = itf.linked if itf is not None else torch.zeros_like(ended)
        levels.clear(ended & ~linked)
        if itf is not None and itf.advance():
            itf.step(levels)

    def _end_window(self, cause: CategoricalCause) -> None:
        members = self.members(cause.name)
        if members:
            evidence = combine_evidence(*[h.accumulated for h in members])
        else:
            evidence = torch.zeros_like(cause.probs)
        for listener in self.listeners:
            listener(cause, evidence)
        cause.compare(evidence)
        for h in members:
            h.reset(self.batch_size)

    # ------------------------------------------------------------------ undo
    def _snapshot(self) -> tuple[dict, list[tuple[nn.Module, str]]]:
        """The whole state (``state_dict``, cloned) and the buffers that are ``None`` (absent from it)."""
        state = {k: v.clone() if isinstance(v, torch.Tensor) else copy.deepcopy(v) for k, v in self.state_dict().items()}
        empty = [(m, name) for m in self.modules() for name, b in m._buffers.items() if b is None]
        return state, empty

    def _restore(self, snapshot: tuple[dict, list[tuple[nn.Module, str]]]) -> None:
        state, empty = snapshot
        for module, name in empty:
            module._buffers[name] = None
        self.load_state_dict(state)
        self._pending = {}
        self._pending_levels = None
