"""Buffers whose shape depends on the run (the batch size), restored from a checkpoint of any batch size."""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["ResizableBuffers"]


class ResizableBuffers(nn.Module):
    """A module whose buffers named in ``_resizable`` take the checkpoint's shape when a state dict is loaded.

    ``load_state_dict`` copies into existing tensors and refuses a shape change; beliefs, actions and
    sensor histories are sized by the batch, so they are re-allocated to the saved shape first.
    """

    _resizable: tuple[str, ...] = ()

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs):
        for key in self._resizable:
            value = state_dict.get(prefix + key)
            if value is not None:
                setattr(self, key, torch.empty_like(value))
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)
