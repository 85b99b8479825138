r"""The summed free energy of many Gaussian terms in a fixed number of tensor ops.

Every term ``t`` of an agent is ``E_t = ½ ε_tᵀ Π_t ε_t − ½ log|Π_t|`` (``eq:pred_error``, as
:func:`~pcaif.core.precision.gaussian_energy`). :class:`SummedEnergy` computes all of them at once: the
errors of every term flattened side by side into one ``(B, N)`` tensor, squared and weighted by their ``½ Π``
broadcast to one weight an entry, then summed term by term by one ``index_add`` over each entry's term (so an
overflowing term is ``inf`` alone, not the others), less the ``½ log|Π_t|`` constants. The gradient of ``F = Σ_t E_t`` is
then a handful of backward ops too, instead of a few for every term.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch.fx.experimental.proxy_tensor import get_proxy_mode

from .precision import Precision

__all__ = ["SummedEnergy"]


class SummedEnergy:
    """``(F (B,), E (B, T))`` of the terms ``[(ε_t (B, *E_t), Π_t)]``: their sum and each term's energy.

    The weights, the entries' terms and the constants depend only on the precisions and the errors' shapes;
    they are kept from one call to the next while those stay the same (the same tensors at the same storage,
    not changed in place, same shapes, dtype and device), and built afresh where a precision is learnable (so
    that its gradient flows), the call is traced (:meth:`~pcaif.Agent.compile_update` reads the precisions
    live) or runs under ``torch.inference_mode`` (whose tensors a later step could not save for its
    gradient). An in-place write autograd does not see (``precision.log_value.data.add_(…)``) is not seen
    here either: change a fixed precision by assigning it, or in place outside ``.data``.
    """

    def __init__(self):
        self._key: tuple | None = None
        self._layout: tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None = None
        self._held: list[torch.Tensor] = []  # the keyed precisions, alive while their ids are the key

    def __call__(self, errors: Sequence[tuple[torch.Tensor, Precision]]) -> tuple[torch.Tensor, torch.Tensor]:
        flat = torch.cat([eps.reshape(eps.shape[0], -1) for eps, _ in errors], dim=1)  # (B, N)
        weights, segments, constants = self._layout_for(errors, flat)
        weighted = flat.square() * weights  # (B, N), in the promoted dtype of the constants
        energies = weighted.new_zeros(flat.shape[0], constants.shape[0]).index_add(1, segments, weighted) + constants
        return energies.sum(1), energies

    def _layout_for(self, errors, flat: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(½Π (N,), term of each entry (N,), −½ log|Π| (T,))``, kept or built."""
        logs = [precision.log_value for _, precision in errors]
        live = (
            any(log.requires_grad for log in logs)
            or get_proxy_mode() is not None
            or torch.compiler.is_compiling()
            or torch.is_inference_mode_enabled()
        )
        if live:
            return _layout(errors, flat)
        key = (
            flat.dtype,
            flat.device,
            *((eps.shape[1:], id(p.log_value), p.log_value.data_ptr(), p.log_value._version) for eps, p in errors),
        )
        if key != self._key:
            self._layout, self._key, self._held = _layout(errors, flat), key, logs
        return self._layout


def _layout(errors, flat: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    weights, constants, sizes = [], [], []
    for eps, precision in errors:
        shape = eps.shape[1:]
        precision.check(shape)
        value = precision.value
        weights.append((0.5 * value).expand(shape).reshape(-1))
        count = math.prod(shape) // max(value.numel(), 1)  # entries that share each precision value
        constants.append((-0.5 * count) * precision.log_value.sum())
        sizes.append(math.prod(shape))
    weights = torch.cat(weights)
    dtype = torch.promote_types(flat.dtype, weights.dtype)
    terms, counts = torch.arange(len(sizes), device=flat.device), torch.tensor(sizes, device=flat.device)
    segments = torch.repeat_interleave(terms, counts, output_size=sum(sizes))  # (N,): each entry's term
    return weights, segments, torch.stack(constants).to(dtype)
