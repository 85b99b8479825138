"""Intentions ``iₘ(x) = Wₘ x + bₘ`` and the dynamics they induce (``eq:intention``, ``eq:intention_dyn``)."""

from __future__ import annotations

import torch
from torch import nn

from .precision import as_float_tensor

__all__ = ["Attractor", "Intentions", "copy_intentions", "follow_intentions"]


class Intentions(nn.Module):
    r"""``M`` intentions over a flattened state, and the dynamics ``f(x, v) = Σₘ vₘ (iₘ(x) − x)``.

    Args:
        weights: ``W`` of shape ``(M, n, n)`` with ``n`` the number of state entries.
        biases: ``b`` of shape ``(M, n)``.
        learnable: make ``W`` and ``b`` parameters.

    Called as dynamics, ``forward(x (B, *S), v (B, Kv, M))`` uses the 0th order of ``v`` as the gains.
    """

    def __init__(self, weights: torch.Tensor, biases: torch.Tensor, learnable: bool = False):
        super().__init__()
        weights, biases = torch.as_tensor(weights), torch.as_tensor(biases)
        if weights.dim() != 3 or weights.shape[1] != weights.shape[2] or biases.shape != weights.shape[:2]:
            raise ValueError(
                f"intentions: weights must be (M, n, n) and biases (M, n), got {tuple(weights.shape)} and {tuple(biases.shape)}"
            )
        if learnable:
            self.weights, self.biases = nn.Parameter(weights.clone()), nn.Parameter(biases.clone())
        else:
            self.register_buffer("weights", weights.clone())
            self.register_buffer("biases", biases.clone())

    @property
    def count(self) -> int:
        return self.weights.shape[0]

    def intentional_states(self, x: torch.Tensor) -> torch.Tensor:
        """``iₘ(x)`` for every intention: ``(B, M, *S)``."""
        flat = x.flatten(1)
        out = torch.einsum("mij,bj->bmi", self.weights, flat) + self.biases
        return out.reshape(x.shape[0], self.count, *x.shape[1:])

    def attractors(self, x: torch.Tensor) -> torch.Tensor:
        """``e_{i,m} = iₘ(x) − x``: ``(B, M, *S)``."""
        return self.intentional_states(x) - x.unsqueeze(1)

    def forward(self, x: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
        gains = v[:, 0]  # (B, M)
        if gains.shape[1:] != (self.count,):
            raise ValueError(f"intentions: causes of shape {tuple(v.shape)}, expected (B, Kv, {self.count})")
        # Σₘ vₘ (Wₘ x + bₘ − x) with matrix products: a handful of tensor ops, where the einsums of attractors() are dozens
        flat = x.flatten(1)  # (B, n)
        states = (flat @ self.weights.flatten(0, 1).T).view(x.shape[0], self.count, -1)  # (B, M, n): Wₘ x
        mixed = torch.bmm(gains.unsqueeze(1), states).squeeze(1) + gains @ self.biases  # Σₘ vₘ (Wₘ x + bₘ)
        return (mixed - gains.sum(1, keepdim=True) * flat).reshape(x.shape)


class Attractor(nn.Module):
    r"""A point attractor ``f = k (ρ − x)`` (``eq:rho_dyn``) or ``f = k (v − x) + v'`` (``eq:attr``).

    With a fixed ``target`` this is ``eq:rho_dyn``. Without one the target is the hidden cause; if the
    cause is a path ``ṽ = [v, v', …]`` its velocity is added, so that the error ``v − x`` itself decays
    as ``ė = −k e``: the attractor then follows a moving target without the lag ``v'/k`` of the static
    form.

    Args:
        target: fixed ``ρ`` (broadcastable to the state) or ``None`` to use the cause.
        gain: ``k``.
    """

    def __init__(self, target: torch.Tensor | float | None = None, gain: float = 1.0):
        super().__init__()
        self.register_buffer("target", None if target is None else as_float_tensor(target))
        self.gain = gain

    def forward(self, x: torch.Tensor, v: torch.Tensor | None) -> torch.Tensor:
        if self.target is not None:
            return self.gain * (self.target - x)
        if v is None:
            raise ValueError("attractor: no fixed target and the unit has no hidden causes")
        out = self.gain * (v[:, 0] - x)
        return out + v[:, 1] if v.shape[1] > 1 else out


def copy_intentions(entities: int, joints: int, targets: list[int]) -> Intentions:
    """One intention per target entity: the self's configuration becomes the target's, the rest stays."""
    n = entities * joints
    weights = torch.zeros(len(targets), n, n)
    eye = torch.eye(joints)
    for m, target in enumerate(targets):
        for e in range(1, entities):
            weights[m, e * joints : (e + 1) * joints, e * joints : (e + 1) * joints] = eye
        weights[m, :joints, target * joints : (target + 1) * joints] = eye
    return Intentions(weights, torch.zeros(len(targets), n))


def follow_intentions(entities: int, gain: float) -> Intentions:
    """``iₘ(x)``: the self (entity 0) moves toward entity ``m + 1`` at rate ``gain``, the others stay (1 joint each)."""
    count = entities - 1
    weights = torch.eye(entities).expand(count, entities, entities).clone()
    for m in range(count):
        weights[m, 0, 0] = 1 - gain
        weights[m, 0, m + 1] = gain
    return Intentions(weights, torch.zeros(count, entities))
