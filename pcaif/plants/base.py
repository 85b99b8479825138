"""The plant protocol: the generative process, kept apart from the agent's generative model."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import torch

__all__ = ["Plant", "Observation", "add_noise"]

Observation = dict[str, torch.Tensor]


@runtime_checkable
class Plant(Protocol):
    """A batched simulator, in the spirit of ``gymnasium.Env``.

    ``reset(seed)`` returns the first observations; ``step(action)`` applies a ``(B, A)`` command and
    returns ``(observations, info)`` (``None`` = no command), where ``info`` holds the noise-free ground truth. Each plant
    owns its ``torch.Generator``: no global random state is read or written. ``state_dict``/``load_state_dict`` capture everything,
    generator included, so that a checkpointed run resumes exactly.
    """

    batch_size: int
    last_observation: Observation

    def reset(self, seed: int | None = None) -> Observation: ...

    def step(self, action: torch.Tensor | None) -> tuple[Observation, Observation]: ...

    def state_dict(self) -> dict: ...

    def load_state_dict(self, state: dict) -> None: ...


def add_noise(info: Observation, noise: dict[str, float], generator: torch.Generator, plant: str) -> Observation:
    """The observations: ``info`` with seeded Gaussian noise of std ``noise[key]`` added to each named key."""
    obs = dict(info)
    for key, std in noise.items():
        if key not in obs:
            raise ValueError(f"{plant}: noise for unknown observation '{key}' (observations: {sorted(obs)})")
        value = obs[key]
        obs[key] = value + std * torch.randn(value.shape, generator=generator, dtype=value.dtype, device=value.device)
    return obs
