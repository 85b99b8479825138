"""Errors raised by pcaif, and the input checks that raise them."""

from __future__ import annotations

from collections.abc import Sequence

import torch

__all__ = ["DataError", "DivergenceError", "check_shape", "check_tensor"]


class DivergenceError(RuntimeError):
    """A belief update produced NaN or Inf; the agent's state was left as it was before the step."""


class DataError(ValueError):
    """An input file (a data set, a checkpoint) is missing, unreadable or holds the wrong contents.

    The message names the config key and the file and, where it can, the row, column or array.
    """


def check_tensor(name: str, value: torch.Tensor, shape: Sequence[int | None] | None = None) -> None:
    """Raise ``ValueError`` unless ``value`` is a finite tensor of ``shape`` (``None`` = any shape; a
    ``None`` entry = any size)."""
    check_shape(name, value, shape)
    if not torch.isfinite(value).all():
        raise ValueError(f"{name}: contains NaN or Inf")


def check_shape(name: str, value: torch.Tensor, shape: Sequence[int | None] | None = None) -> None:
    """Raise ``ValueError`` unless ``value`` is a tensor of ``shape`` (``None`` = any shape; a ``None``
    entry = any size). Its values are not read."""
    if not isinstance(value, torch.Tensor):
        raise ValueError(f"{name}: expected a tensor, got {type(value).__name__}")
    if shape is not None:
        _check_shape(name, value, shape)


def _check_shape(name: str, value: torch.Tensor, shape: Sequence[int | None]) -> None:
    want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
    if value.dim() != len(shape) or any(s is not None and s != v for s, v in zip(shape, value.shape, strict=False)):
        raise ValueError(f"{name}: expected shape {want}, got {tuple(value.shape)}")
