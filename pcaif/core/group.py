"""Several agents acting in one plant: each sees its own view of the observations and moves its own joints."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import torch
from torch import nn

from .agent import Agent, StepOutput, categorical
from .unit import Beliefs

__all__ = ["AgentGroup"]

View = Callable[[Mapping[str, torch.Tensor]], Mapping[str, torch.Tensor]]


class AgentGroup(nn.Module):
    """Independent agents sharing one plant (``fig:frames_objects``): they interact only through the world.

    Each member reads the plant's observations through its ``view`` (what it can sense, in the order its
    model expects) and writes its action into its ``joints`` of the plant's action vector; joints no member
    drives get zero. A step steps every member (each descends its own free energy); the group's free energy
    and terms are the members', with unit names kept apart (unit names must differ across members).

    Args:
        members: ``{name: (agent, view, joints)}``.
        action_dim: size of the plant's action vector.
    """

    def __init__(self, members: Mapping[str, tuple[Agent, View, Sequence[int]]], action_dim: int):
        super().__init__()
        self.agents = nn.ModuleDict({name: agent for name, (agent, _, _) in members.items()})
        self.views = {name: view for name, (_, view, _) in members.items()}
        names = [u for agent in self.agents.values() for u in agent.units]
        if len(set(names)) != len(names):
            raise ValueError(f"agent group: unit names must differ across members, got {names}")
        for name, (agent, _, joints) in members.items():
            size = None if agent.action_map is None else agent.action_map.action_dim
            if size != len(joints):
                raise ValueError(f"agent group: member '{name}' drives {len(joints)} joints but its action map has size {size}")
            if not all(0 <= j < action_dim for j in joints):
                raise ValueError(f"agent group: member '{name}' has joints {list(joints)} outside 0..{action_dim - 1}")
            self.register_buffer(f"joints_{name}", torch.tensor(list(joints)))
        self.action_dim = action_dim
        self.action = None

    @property
    def units(self) -> dict:
        return {n: u for agent in self.agents.values() for n, u in agent.units.items()}

    @property
    def batch_size(self) -> int:
        return next(iter(self.agents.values())).batch_size

    def beliefs(self) -> Beliefs:
        return {n: b for agent in self.agents.values() for n, b in agent.beliefs().items()}

    def categorical(self) -> dict[str, torch.Tensor]:
        """Every member's categorical beliefs (a hybrid member's causes, levels and discrete posteriors, see
        :meth:`~pcaif.hybrid.HybridAgent.categorical`), as ``<member>/<name>``; members without any give none."""
        return {f"{member}/{name}": probs for member, agent in self.agents.items() for name, probs in categorical(agent).items()}

    def reset(self, batch_size: int | None = None) -> None:
        for agent in self.agents.values():
            agent.reset(batch_size)

    @property
    def substeps(self) -> int:
        return next(iter(self.agents.values())).substeps

    @substeps.setter
    def substeps(self, value: int) -> None:
        for agent in self.agents.values():
            agent.substeps = value

    def compile_update(self, **kwargs) -> AgentGroup:
        for agent in self.agents.values():
            agent.compile_update(**kwargs)
        return self

    def step(self, obs: Mapping[str, torch.Tensor]) -> StepOutput:
        outs = {name: agent.step(self.views[name](obs)) for name, agent in self.agents.items()}
        ref = next(iter(outs.values())).action
        action = ref.new_zeros(ref.shape[0], self.action_dim)
        for name, out in outs.items():
            action[:, getattr(self, f"joints_{name}")] = out.action
        self.action = action
        terms = {k: v for out in outs.values() for k, v in out.terms.items()}
        return StepOutput(torch.stack([o.free_energy for o in outs.values()]).sum(0), terms, action)
