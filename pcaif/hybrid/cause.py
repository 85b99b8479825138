r"""Discrete hidden causes ``v ~ Cat(H_v)`` (``eq:pref_v``) shared by one or more hybrid units."""

from __future__ import annotations

import torch

from ..core.buffers import ResizableBuffers
from ..core.errors import check_tensor
from ..discrete.model import NORMALISATION_ATOL  # how far Σ_m H_m may be from 1 (float32 A s rounds to ~1e-7 an entry)
from .reduction import model_comparison

__all__ = ["CategoricalCause"]


class CategoricalCause(ResizableBuffers):
    r"""A categorical cause over ``M`` intentions with prior ``H_v``, compared with evidence every ``window`` steps.

    The current probabilities ``v`` (:attr:`probs`, ``(B, M)``) weight the reduced priors of every member
    unit (``eq:traj_prior``) and stay fixed during a window. At the window's end the accumulated
    log-evidence ``l`` of the members is compared with the prior: ``v ← σ(ln H_v + l)`` (``eq:disc_v``).
    ``v`` starts at ``H_v``.

    Hooks for a discrete model above (``v_τ = σ(ln A s_τ + l_τ)``):

    * :meth:`set_prior` sets ``H_v`` (probabilities or log-probabilities, ``(M,)`` or ``(B, M)``); the new
      prior enters the next comparison. Called from a window listener of
      :class:`~pcaif.hybrid.HybridAgent`, it enters the comparison of the window that just ended.
    * :attr:`last_evidence` holds ``l`` ``(B, M)`` of the last completed window (zeros before the first);
      listeners receive it as an argument.

    Args:
        name: the cause's name (how units refer to it).
        count: ``M``.
        window: ``T``, the number of continuous steps over which evidence accumulates (``eq:log_ev``).
        prior: ``H_v`` ``(M,)`` probabilities; ``None`` is uniform. :meth:`reset` returns to it.
        batch_size: ``B``.
    """

    _resizable = ("log_prior", "probs", "last_evidence")

    def __init__(self, name: str, count: int, *, window: int, prior: torch.Tensor | None = None, batch_size: int = 1):
        super().__init__()
        if count < 1 or window < 1:
            raise ValueError(f"cause '{name}': count and window must be >= 1, got {count}, {window}")
        self.name, self.count, self.window = name, count, window
        base = torch.full((count,), 1.0 / count) if prior is None else torch.as_tensor(prior, dtype=torch.get_default_dtype())
        self._check_probs("prior", base, batch_size)
        if base.dim() != 1:
            raise ValueError(f"cause '{name}': the initial prior must be (M,) = ({count},), got {tuple(base.shape)}")
        self.register_buffer("base_log_prior", base.log())
        self.register_buffer("log_prior", torch.empty(0))
        self.register_buffer("probs", torch.empty(0))
        self.register_buffer("last_evidence", torch.empty(0))
        self.register_buffer("step_in_window", torch.zeros((), dtype=torch.long))
        self.reset(batch_size)

    @property
    def batch_size(self) -> int:
        return self.probs.shape[0]

    def reset(self, batch_size: int | None = None) -> None:
        """Prior back to the initial ``H_v``, ``v = H_v``, no evidence, a new window."""
        b = self.batch_size if batch_size is None else batch_size
        self.log_prior = self.base_log_prior.expand(b, self.count).clone()
        self.probs = self.log_prior.exp()
        self.last_evidence = torch.zeros_like(self.probs)
        self.step_in_window.zero_()

    # ------------------------------------------------------------------ hooks
    def set_prior(self, probs: torch.Tensor | None = None, *, log_prior: torch.Tensor | None = None) -> None:
        """Set ``H_v`` from probabilities ``(M,)``/``(B, M)`` summing to 1, or from their logarithms.

        Raises:
            ValueError: neither or both given, wrong shape, NaN, negative or not normalised; nothing changes.
        """
        if (probs is None) == (log_prior is None):
            raise ValueError(f"cause '{self.name}': give exactly one of probs and log_prior")
        if probs is not None:
            probs = torch.as_tensor(probs).to(self.probs)
            self._check_probs("prior", probs, self.batch_size)
            log_prior = probs.log()
        else:
            log_prior = torch.as_tensor(log_prior).to(self.probs)
            self._check_log_probs("log_prior", log_prior)
        self.log_prior = log_prior.expand(self.batch_size, self.count).clone()

    def advance(self) -> bool:
        """Count one continuous step; ``True`` when the window is complete (then call :meth:`compare`)."""
        self.step_in_window += 1
        return int(self.step_in_window) >= self.window

    def compare(self, log_evidence: torch.Tensor) -> torch.Tensor:
        """End a window: ``v ← σ(ln H_v + l)`` (``eq:disc_v``), keep ``l`` in :attr:`last_evidence`; returns ``v``."""
        check_tensor(f"cause '{self.name}': log_evidence", log_evidence, (self.batch_size, self.count))
        self.last_evidence = log_evidence.detach().clone()
        self.probs = model_comparison(self.log_prior, self.last_evidence)
        self.step_in_window.zero_()
        return self.probs

    # ------------------------------------------------------------------ checks
    def _check_shape(self, field: str, value: torch.Tensor, batch_size: int) -> None:
        if value.shape not in ((self.count,), (batch_size, self.count)):
            raise ValueError(
                f"cause '{self.name}': {field} must be (M,) = ({self.count},) or (B, M) = ({batch_size}, {self.count}), "
                f"got {tuple(value.shape)}"
            )

    def _check_probs(self, field: str, probs: torch.Tensor, batch_size: int) -> None:
        self._check_shape(field, probs, batch_size)
        if not torch.isfinite(probs).all() or (probs < 0).any():
            raise ValueError(f"cause '{self.name}': {field} must hold finite probabilities >= 0, got {probs.tolist()}")
        total = probs.sum(-1)
        if ((total - 1).abs() > NORMALISATION_ATOL).any():
            raise ValueError(f"cause '{self.name}': {field} must sum to 1 over the M intentions, sums are {total.tolist()}")

    def _check_log_probs(self, field: str, log_probs: torch.Tensor) -> None:
        self._check_shape(field, log_probs, self.batch_size)
        if torch.isnan(log_probs).any() or (log_probs == float("inf")).any():
            raise ValueError(f"cause '{self.name}': {field} must not hold NaN or +inf, got {log_probs.tolist()}")
        total = torch.logsumexp(log_probs, dim=-1)
        if not torch.isfinite(total).all() or ((total.exp() - 1).abs() > NORMALISATION_ATOL).any():
            raise ValueError(
                f"cause '{self.name}': {field} must be normalised (logsumexp 0 over the M intentions), got {total.tolist()}"
            )

    def extra_repr(self) -> str:
        return f"name={self.name!r}, count={self.count}, window={self.window}"
