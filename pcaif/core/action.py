"""Action maps: the reflex arcs that turn proprioceptive prediction errors into motor commands."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from .precision import as_float_tensor

__all__ = ["ActionMap", "LinearActionMap"]


class ActionMap(nn.Module):
    r"""Base class: ``∂F/∂a = (∂õ_p/∂a)ᵀ ∂F/∂õ_p`` for one modality of one unit (``eq:motor``).

    The agent differentiates the free energy with respect to the observation ``õ_p`` itself
    (``∂F/∂õ_p = Π_p ε_p``) and asks the action map for the chain rule, so the model never sees the
    plant's internals: only the assumed sensitivity of the sensation to the command.

    Subclasses implement :meth:`vjp`; ``unit`` and ``modality`` name the proprioceptive likelihood.
    """

    def __init__(self, unit: str, modality: str, action_dim: int):
        super().__init__()
        self.unit, self.modality, self.action_dim = unit, modality, action_dim

    def vjp(self, action: torch.Tensor, grad_obs: torch.Tensor) -> torch.Tensor:
        """``(∂õ/∂a)ᵀ grad_obs``: ``grad_obs`` is ``(B, Ko, *O)``, the result ``(B, A)``."""
        raise NotImplementedError


class LinearActionMap(ActionMap):
    r"""``õ⁽ᵏ⁾ ≈ Jₖ a``: a constant sensitivity for each observed order.

    For velocity-controlled joints observed as angles and velocities, ``o_{t+1} = o_t + Δt a`` and
    ``o' = a``, so ``jacobian = [Δt, 1]``: the angle error gives the integral action and the velocity
    error damps it.

    Args:
        jacobian: one entry per order, each a scalar (times the identity) or an ``(O, A)`` matrix.
    """

    def __init__(self, unit: str, modality: str, action_dim: int, jacobian: Sequence[float | torch.Tensor]):
        super().__init__(unit, modality, action_dim)
        mats = [as_float_tensor(j) for j in jacobian]
        if any(m.dim() not in (0, 2) for m in mats):
            raise ValueError(f"action map '{unit}/{modality}': each jacobian entry must be a scalar or (O, A) matrix")
        self.scalar = all(m.dim() == 0 for m in mats)
        self.register_buffer("jacobian", torch.stack(mats) if self.scalar or len({m.shape for m in mats}) == 1 else None)
        if self.jacobian is None:
            raise ValueError(f"action map '{unit}/{modality}': jacobian entries must all be scalars or all the same shape")

    def vjp(self, action: torch.Tensor, grad_obs: torch.Tensor) -> torch.Tensor:
        ko = grad_obs.shape[1]
        if ko > self.jacobian.shape[0]:
            raise ValueError(
                f"action map '{self.unit}/{self.modality}': {ko} observed orders, jacobian has {self.jacobian.shape[0]}"
            )
        g = grad_obs.flatten(2)  # (B, Ko, O)
        if self.scalar:
            out = (self.jacobian[:ko, None] * g).sum(1)
        else:
            out = torch.einsum("bko,koa->ba", g, self.jacobian[:ko])
        if out.shape[1] != self.action_dim:
            raise ValueError(
                f"action map '{self.unit}/{self.modality}': gives {out.shape[1]} commands, expected {self.action_dim}"
            )
        return out
