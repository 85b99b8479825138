"""Precisions (inverse variances) of Gaussian prediction errors."""

from __future__ import annotations

import math

import torch
from torch import nn

__all__ = ["Precision", "gaussian_energy", "as_float_tensor"]


def as_float_tensor(value) -> torch.Tensor:
    """A floating tensor: tensors keep their floating dtype, numbers and lists get the default dtype."""
    if isinstance(value, torch.Tensor) and value.is_floating_point():
        return value
    return torch.as_tensor(value, dtype=torch.get_default_dtype())


def gaussian_energy(eps: torch.Tensor, precision: torch.Tensor, log_precision: torch.Tensor | None = None) -> torch.Tensor:
    r"""Energy of a Gaussian prediction error, per batch element.

    .. math:: E = \tfrac12 \varepsilon^T \Pi \varepsilon - \tfrac12 \ln|\Pi|

    Args:
        eps: prediction error ``(B, *E)``.
        precision: diagonal precision broadcastable to ``E`` (a scalar or any trailing shape).
        log_precision: ``ln Π`` when the caller has it (a :class:`Precision` stores it), to save the log.

    Returns:
        ``(B,)`` energies.
    """
    log_precision = torch.log(precision) if log_precision is None else log_precision
    quad = (eps.square() * (0.5 * precision)).flatten(1).sum(1)
    count = math.prod(eps.shape[1:]) // max(precision.numel(), 1)  # entries that share each precision value
    return quad - (0.5 * count) * log_precision.sum()


class Precision(nn.Module):
    """A fixed or learnable, scalar or diagonal precision ``Π``.

    Learnable precisions are log-parameterised (``Π = exp(λ)``), so an optimiser can never make them
    non-positive; the energy carries ``-½ log|Π|``, which keeps learning a precision well posed.

    Args:
        value: positive scalar or tensor (the diagonal; any shape that broadcasts to the errors it
            weights, e.g. ``(K, *S)`` to give each temporal order its own precision).
        learnable: if ``True`` the log-precision is an ``nn.Parameter``.
        name: used in error messages.

    Raises:
        ValueError: if any entry of ``value`` is not a finite positive number.
    """

    def __init__(self, value: float | torch.Tensor, learnable: bool = False, name: str = "precision"):
        super().__init__()
        value = as_float_tensor(value)
        if not torch.isfinite(value).all() or (value <= 0).any():
            raise ValueError(
                f"{name}: precisions must be finite and > 0, got {value.tolist()} "
                "(to switch a term off, leave the precision out instead of setting it to 0)"
            )
        self.name = name
        self.learnable = learnable
        self._checked: set[torch.Size] = set()  # error shapes already known to fit
        log_value = value.log()
        if learnable:
            self.log_value = nn.Parameter(log_value)
        else:
            self.register_buffer("log_value", log_value)

    @property
    def value(self) -> torch.Tensor:
        """The precision ``Π`` itself (same shape as ``log_value``)."""
        return self.log_value.exp()

    def energy(self, eps: torch.Tensor) -> torch.Tensor:
        """``½ εᵀΠε − ½ log|Π|`` per batch element; ``eps`` is ``(B, *E)``."""
        self.check(eps.shape[1:])
        return gaussian_energy(eps, self.value, self.log_value)

    def check(self, error_shape: torch.Size) -> None:
        """Raise ``ValueError`` if ``Π`` does not broadcast to errors of ``error_shape`` (batch excluded)."""
        if error_shape not in self._checked:
            self._check_shape(self.log_value.shape, error_shape)
            self._checked.add(error_shape)

    def _check_shape(self, shape: torch.Size, error_shape: torch.Size) -> None:
        try:
            fits = torch.broadcast_shapes(shape, error_shape) == error_shape
        except RuntimeError:
            fits = False
        if not fits:
            raise ValueError(
                f"{self.name}: precision of shape {tuple(shape)} does not broadcast to errors of "
                f"shape {tuple(error_shape)} (batch dimension excluded)"
            )

    def extra_repr(self) -> str:
        return f"name={self.name!r}, shape={tuple(self.log_value.shape)}, learnable={self.learnable}"
