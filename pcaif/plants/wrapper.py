"""A plant around another plant, in the manner of Gymnasium's ``Wrapper``: everything delegates by default."""

from __future__ import annotations

from typing import Any

import torch

from .base import Observation, Plant

__all__ = ["PlantWrapper"]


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
