"""Sensors: turn a plant's observations into a unit's (generalized) observations."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import torch
from torch import nn

from .buffers import ResizableBuffers
from .errors import check_shape

__all__ = ["HistorySensor", "Sensor", "SensorMap", "backward_differences"]


def backward_differences(sample: torch.Tensor, history: torch.Tensor, dt: float, orders: int, available: int) -> torch.Tensor:
    """``(B, orders, *O)``: ``sample`` and, for ``k ≥ 1``, the ``k``-th backward difference of ``history``
    ``(B, orders, *O)`` (newest first) divided by ``dtᵏ``, zero where fewer than ``k + 1`` samples are ``available``."""
    out, diff = [sample], history
    for k in range(1, orders):
        diff = (diff[:, :-1] - diff[:, 1:]) / dt
        out.append(diff[:, 0] if k < available else torch.zeros_like(sample))
    return torch.stack(out, dim=1)


class HistorySensor(ResizableBuffers):
    """A sensor that keeps past samples: :meth:`read` returns the new history, :meth:`commit` stores it once
    the agent's step succeeded (and counts the samples), :meth:`reset` forgets it."""

    _resizable = ("history",)

    def __init__(self):
        super().__init__()
        self.register_buffer("history", None)  # (B, K, *O), newest sample first
        self.register_buffer("count", torch.zeros((), dtype=torch.long))

    def commit(self, history: torch.Tensor | None) -> None:
        if history is not None:
            self._buffers["history"] = history  # a buffer: stored without nn.Module.__setattr__'s search
            self.count += 1

    def reset(self) -> None:
        self.history = None
        self.count.zero_()


class Sensor(HistorySensor):
    """One modality of one unit, fed from one or more keys of the plant's observations.

    Args:
        source: a key of the plant's observation dict, or a list of keys that are the successive
            temporal orders (e.g. ``["joint_angles", "joint_velocities"]``), or, with ``stack``, the
            entities of one modality (e.g. ``["hand", "ball", "square"]`` → ``(B, 1, 3, 2)``).
        unit: receiving unit; modality: its likelihood.
        orders: with a single ``source``, the number of orders to embed: order ``k`` is the ``k``-th
            backward difference of the last samples divided by ``dtᵏ`` (zero until enough samples arrived).
        dt: time between samples, in the agent's time units.
        scale: factor applied to the samples (a change of units at the sensory edge).
        stack: the sources are entities stacked on a new axis after the order axis, not orders.
    """

    def __init__(
        self,
        source: str | Sequence[str],
        unit: str,
        modality: str,
        orders: int = 1,
        dt: float = 1.0,
        scale: float = 1.0,
        stack: bool = False,
    ):
        super().__init__()
        self.scale = scale
        self.sources = [source] if isinstance(source, str) else list(source)
        self.stack = stack
        as_orders = len(self.sources) > 1 and not stack
        if as_orders and orders not in (1, len(self.sources)):
            raise ValueError(f"sensor '{unit}/{modality}': orders={orders} but {len(self.sources)} sources")
        self.unit, self.modality = unit, modality
        self.embed_orders = 1 if as_orders else orders

        self.dt = dt

    def read(self, obs: Mapping[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Return the observation ``(B, Ko, *O)`` and the new history (committed by :meth:`commit`).

        Raises:
            ValueError: a source is missing, is not a tensor, or the sources' shapes differ. NaN/Inf
                are not looked for here: :meth:`Agent.step <pcaif.Agent.step>` checks what it was given once.
        """
        for key in self.sources:
            if key not in obs:
                raise ValueError(f"sensor '{self.unit}/{self.modality}': observation '{key}' missing (got {sorted(obs)})")
            check_shape(f"observation '{key}'", obs[key])
        if len(self.sources) > 1 or self.stack:
            shapes = {k: tuple(obs[k].shape) for k in self.sources}
            if len(set(shapes.values())) > 1:
                raise ValueError(f"sensor '{self.unit}/{self.modality}': its sources must have one shape, got {shapes}")
            stacked = self.scale * torch.stack([obs[k] for k in self.sources], dim=1)
            if not self.stack:
                return stacked, None
            sample = stacked
        else:
            sample = obs[self.sources[0]] if self.scale == 1 else self.scale * obs[self.sources[0]]
        if self.embed_orders == 1:
            return sample.unsqueeze(1), None
        if self.history is None or self.history.shape[0] != sample.shape[0] or self.count == 0:
            history = sample.unsqueeze(1).expand(-1, self.embed_orders, *sample.shape[1:]).clone()
        else:
            history = torch.cat([sample.unsqueeze(1), self.history[:, :-1]], dim=1)
        n = int(min(self.count.item() + 1, self.embed_orders))
        return backward_differences(sample, history, self.dt, self.embed_orders, n), history


class SensorMap(nn.Module):
    """All sensors of an agent: ``read(obs)`` gives ``{unit: {modality: (B, Ko, *O)}}``."""

    def __init__(self, sensors: Sequence[Sensor]):
        super().__init__()
        self.sensors = nn.ModuleList(sensors)

    @property
    def sources(self) -> list[str]:
        """The observation keys the sensors read, in reading order (a key read twice appears twice)."""
        return [key for sensor in self.sensors for key in sensor.sources]

    def read(self, obs: Mapping[str, torch.Tensor]):
        """``({unit: {modality: (B, Ko, *O)}}, pending histories)``; the histories are stored by :meth:`commit`."""
        inputs: dict[str, dict[str, torch.Tensor]] = {}
        pending = []
        for sensor in self.sensors:
            value, history = sensor.read(obs)
            inputs.setdefault(sensor.unit, {})[sensor.modality] = value
            pending.append((sensor, history))
        return inputs, pending

    @staticmethod
    def commit(pending) -> None:
        for sensor, history in pending:
            sensor.commit(history)

    def reset(self) -> None:
        for sensor in self.sensors:
            sensor.reset()
