"""The agent's likelihood of the target angle (the hidden cause)."""

from __future__ import annotations

import torch


def cause_angle(x: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """``g_v``: the identity on the hidden cause, generating the target angle."""
    return v[:, 0]
