"""A plant around another plant, in the manner of Gymnasium's ``Wrapper``: everything delegates by default."""

from __future__ import annotations

from typing import Any

import torch

from .base import Observation, Plant

__all__ = ["ObservationWrapper", "PlantWrapper", "innermost"]


class PlantWrapper:
    """Wraps ``plant``: ``reset``, ``step``, ``batch_size``, ``last_observation`` and any other attribute pass
    through to it unless a subclass overrides them.

    A subclass adds its own state by overriding :meth:`extra_state` and :meth:`load_extra_state`;
    :meth:`state_dict` holds the wrapped plant's under ``"plant"`` and the extra state beside it, so a
    checkpointed run resumes exactly.
    """

    def __init__(self, plant: Plant):
        self.plant = plant

    def __getattr__(self, name: str) -> Any:
        if name == "plant":  # not set yet (during unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.plant, name)

    def reset(self, seed: int | None = None) -> Observation:
        return self.plant.reset(seed)

    def step(self, action: torch.Tensor | None = None) -> tuple[Observation, Observation]:
        return self.plant.step(action)

    def extra_state(self) -> dict:
        """The wrapper's own state (default none)."""
        return {}

    def load_extra_state(self, state: dict) -> None:
        """Restore what :meth:`extra_state` returned."""

    def state_dict(self) -> dict:
        return {"plant": self.plant.state_dict(), **self.extra_state()}

    def load_state_dict(self, state: dict) -> None:
        self.plant.load_state_dict(state["plant"])
        self.load_extra_state({k: v for k, v in state.items() if k != "plant"})


def innermost(plant) -> Plant:
    """The plant at the bottom of a stack of wrappers (``plant`` itself when it is not a :class:`PlantWrapper`)."""
    while isinstance(plant, PlantWrapper):
        plant = plant.plant
    return plant


class ObservationWrapper(PlantWrapper):
    """A wrapper that adds keys to the wrapped plant's observations and ``info``: a subclass implements :meth:`added`,
    and may clear its own state after each reset (:meth:`on_reset`).

    :meth:`reset` resets the wrapped plant, calls :meth:`on_reset` and observes; :meth:`step` adds the keys to what
    the wrapped plant's step returned. A wrapper that acts on the plant after its step (it moves objects) overrides
    :meth:`step` and observes again. The merged observation is stored as the innermost plant's ``last_observation``,
    so that every wrapper reads it and the innermost plant's checkpoint holds it.
    """

    def added(self, info: Observation) -> Observation:
        """The keys to add ``{key: (B, …)}``, from the wrapped plant's ground truth ``info`` and the wrapper's state."""
        raise NotImplementedError

    def on_reset(self) -> None:
        """Clear the wrapper's own state after the wrapped plant's reset (default nothing)."""

    def reset(self, seed: int | None = None) -> Observation:
        self.plant.reset(seed)
        self.on_reset()
        return self.observe()[0]

    def step(self, action: torch.Tensor | None = None) -> tuple[Observation, Observation]:
        return self._add(*self.plant.step(action))

    def observe(self) -> tuple[Observation, Observation]:
        """Observations and ground truth of the current state, with the added keys."""
        return self._add(*self.plant.observe())

    def _add(self, obs: Observation, info: Observation) -> tuple[Observation, Observation]:
        extra = self.added(info)
        obs, info = {**obs, **extra}, {**info, **extra}
        innermost(self).last_observation = obs
        return obs, info
