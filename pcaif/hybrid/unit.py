r"""The hybrid unit: a unit with intentions whose hidden causes are categorical (``fig:hybrid``)."""

from __future__ import annotations

import torch

from ..core.buffers import ResizableBuffers
from ..core.errors import DivergenceError
from ..core.intention import Intentions
from ..core.unit import Unit
from .reduction import reduced_log_evidence

__all__ = ["HybridUnit"]


class HybridUnit(ResizableBuffers):
    r"""Bayesian model reduction over the intentions of one :class:`~pcaif.Unit` (``eq:red_dyn`` – ``eq:log_ev``).

    The unit keeps its own :class:`~pcaif.Intentions` dynamics and its cause belief ``μ_v`` ``(B, 1, M)``:
    the :class:`~pcaif.hybrid.HybridAgent` writes the categorical probabilities ``v`` of the unit's
    :class:`~pcaif.hybrid.CategoricalCause` into ``μ_v`` and holds them there for the whole window
    (the agent's gradient step on ``μ_v`` is discarded). So the unit's dynamics compute exactly the full
    prior of ``eq:traj_prior``,

    .. math:: η'_x = Σ_m v_m f_m(x),\qquad f_m(x) = i_m(x) − x \quad(\text{eq:red\_dyn}),\qquad ε_x = μ'_x − η'_x,

    with every existing part of the unit (likelihoods, energies, recorders, the compiled update)
    unchanged, and ``μ_v`` is what recorders and TensorBoard show as the unit's causes.

    After each step :meth:`log_evidence` gives the reduced log-evidences ``L_m`` ``(B, M)`` of the first
    order (:func:`~pcaif.hybrid.reduced_log_evidence`), with ``μ'`` the unit's posterior velocity,
    ``Π_x`` the dynamics precision of its 0th-order error, ``P_x`` the posterior precision below and
    ``Π_{x,m}`` the reduced precisions. The agent accumulates ``l_m = ∫₀ᵀ L_m dt ≈ Σ_t Δt L_m`` in
    :attr:`accumulated` (``eq:log_ev``).

    Args:
        unit: a unit whose ``dynamics`` is an :class:`~pcaif.Intentions` (any frame: the intentions act
            on the flattened state), with ``cause_shape == (M,)``, one cause order and no ``prior_v``
            (the categorical prior ``H_v`` replaces it).
        cause: name of the :class:`~pcaif.hybrid.CategoricalCause` it shares.
        posterior_precision: ``P_x``, the Laplace precision of the posterior over ``x'``: the curvature of
            the free energy in ``μ'``, i.e. ``Π_x`` plus the precision of every observation of ``x'``
            (for a velocity observed directly with ``Π_o'``: ``Π_x + Π_o'``). Broadcastable to the state
            shape ``S``.
        reduced_precisions: ``Π_{x,m}`` broadcastable to ``(M, *S)``; ``None`` uses ``Π_x`` for every ``m``.

    Raises:
        ValueError: the unit does not fit, a precision is not positive or its shape does not fit, or a
            reduced posterior precision ``P_x + Π_{x,m} − Π_x`` would not be positive.
    """

    _resizable = ("accumulated",)

    def __init__(
        self,
        unit: Unit,
        cause: str,
        *,
        posterior_precision: float | torch.Tensor,
        reduced_precisions: float | torch.Tensor | None = None,
    ):
        super().__init__()
        intentions = self._check_unit(unit)
        self.unit_name, self.cause, self.count = unit.name, cause, intentions.count
        self.state_shape = unit.state_shape
        self.register_buffer("posterior_precision", self._positive("posterior_precision", posterior_precision, self.state_shape))
        self.register_buffer("reduced_precisions", None)
        if reduced_precisions is not None:
            self.reduced_precisions = self._positive("reduced_precisions", reduced_precisions, (self.count, *self.state_shape))
        self._check_reduced_posterior(self._prior_precision(unit))
        self.register_buffer("accumulated", torch.zeros(unit.batch_size, self.count))

    # ------------------------------------------------------------------ checks
    def _check_unit(self, unit: Unit) -> Intentions:
        name = f"hybrid unit '{unit.name}'"
        if not isinstance(unit.dynamics, Intentions):
            raise ValueError(f"{name}: dynamics must be pcaif.Intentions, got {type(unit.dynamics).__name__}")
        m = unit.dynamics.count
        if unit.cause_shape != (m,) or unit.cause_orders != 1:
            raise ValueError(
                f"{name}: needs cause_shape=({m},) (one cause per intention) and cause_orders=1, "
                f"got cause_shape={unit.cause_shape}, cause_orders={unit.cause_orders}"
            )
        if unit.prior_v is not None:
            raise ValueError(f"{name}: has a prior_v; the categorical prior H_v of its cause replaces it, leave prior_v out")
        return unit.dynamics

    def _positive(self, field: str, value, shape) -> torch.Tensor:
        value = torch.as_tensor(value, dtype=torch.get_default_dtype())
        if not torch.isfinite(value).all() or (value <= 0).any():
            raise ValueError(f"hybrid unit '{self.unit_name}': {field} must be finite and > 0, got {value.tolist()}")
        try:
            return torch.broadcast_to(value, shape).reshape(*shape[: len(shape) - len(self.state_shape)], -1).clone()
        except RuntimeError:
            raise ValueError(
                f"hybrid unit '{self.unit_name}': {field} of shape {tuple(value.shape)} does not broadcast to {tuple(shape)}"
            ) from None

    def _check_reduced_posterior(self, prior_precision: torch.Tensor) -> None:
        reduced = prior_precision if self.reduced_precisions is None else self.reduced_precisions
        if (self.posterior_precision + reduced - prior_precision <= 0).any():
            raise ValueError(
                f"hybrid unit '{self.unit_name}': posterior_precision must exceed Π_x − Π_x,m (the reduced posterior "
                f"precision P_x + Π_x,m − Π_x must be > 0); got P_x={self.posterior_precision.tolist()}"
            )

    # ------------------------------------------------------------------ evidence
    def reset(self, batch_size: int) -> None:
        """No evidence accumulated, for ``batch_size`` agents."""
        self.accumulated = self.accumulated.new_zeros(batch_size, self.count)

    @staticmethod
    def _prior_precision(unit: Unit) -> torch.Tensor:
        """``Π_x`` of the 0th-order dynamics error, flattened to ``(n,)``."""
        value = unit.dynamics_precision.value
        return value.expand(unit.orders - 1, *unit.state_shape)[0].reshape(-1)

    def log_evidence(self, unit: Unit, mu_x: torch.Tensor | None = None, probs: torch.Tensor | None = None) -> torch.Tensor:
        r"""``L_m`` ``(B, M)`` at the unit's beliefs (``eq:log_ev``).

        Args:
            unit: the unit this hybrid unit was built for.
            mu_x: state path ``(B, K, *S)``; default the unit's current ``μ̃ₓ``.
            probs: ``v`` ``(B, M)`` weighting the full prior ``η'``; default the unit's ``μ_v``.
        """
        mu_x = unit.mu_x if mu_x is None else mu_x
        probs = unit.mu_v[:, 0] if probs is None else probs
        f = unit.dynamics.attractors(mu_x[:, 0]).flatten(2)  # (B, M, n): f_m = i_m(x) − x
        eta = torch.einsum("bm,bmn->bn", probs, f)  # (B, n): η' = Σ_m v_m f_m
        return reduced_log_evidence(
            mu_x[:, 1].flatten(1), self.posterior_precision, eta, self._prior_precision(unit), f, self.reduced_precisions
        )

    def check_evidence(self, evidence: torch.Tensor, step: int) -> None:
        if not torch.isfinite(evidence).all():
            raise DivergenceError(
                f"hybrid unit '{self.unit_name}': log-evidence at step {step} is NaN/Inf; the beliefs diverge or the "
                "precisions are extreme: try a smaller dt or smaller precisions"
            )

    def accumulate(self, evidence: torch.Tensor, dt: float) -> None:
        """``l ← l + Δt L`` (the integral of ``eq:log_ev``)."""
        self.accumulated = self.accumulated + dt * evidence.detach()

    def extra_repr(self) -> str:
        return f"unit={self.unit_name!r}, cause={self.cause!r}, count={self.count}"
