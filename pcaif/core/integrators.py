r"""How one step of the belief flow is taken: a name-to-class registry of integrators.

Every integrator advances the beliefs of each agent along the flow of ``eq:hidden_update`` and ``eq:v_update``

    dμ̃/dt = D μ̃ − R ∂F/∂μ̃

over one step ``δ`` (``R`` is 1 on the states and the unit's ``cause_rate`` on its causes), from one free
energy ``F (B,)`` evaluated at the beliefs, and returns from the same autograd call ``∂F/∂y`` for the other
tensors ``y`` it is given (the proprioceptive observation, for the action of ``eq:motor``).

* ``"euler"`` (:class:`Euler`, the default): the paper's explicit step ``μ̃ ← μ̃ + δ (D μ̃ − R ∂F/∂μ̃)``.
  It is stable while ``δ λ_max(R H) < 2``, ``H`` the Hessian of ``F``: a stiff precision needs substeps.
* ``"implicit"`` (:class:`LinearlyImplicitEuler`): ``μ̃ ← μ̃ + δ (I + δ R H₊)⁻¹ (D μ̃ − R ∂F/∂μ̃)``, one
  linearised backward-Euler step of the gradient (the shift ``D`` is not in the matrix), per agent: its stiff
  modes are damped at any ``δ λ_max``, at the cost of the agent's Hessian and one eigendecomposition a step.
* ``"exponential"`` (:class:`ExponentialEuler`): ``μ̃ ← μ̃ + δ φ₁(δ (D − R H₊)) (D μ̃ − R ∂F/∂μ̃)``, the exact
  step of the flow linearised at the beliefs, the shift included: stable at any ``δ λ_max`` like the
  implicit step, and a moving path is not slowed by it (one matrix exponential more a Hessian).

All three have the same fixed points (where ``D μ̃ = R ∂F/∂μ̃``).

    >>> get_integrator("implicit")
    LinearlyImplicitEuler(hessian_every=1)
"""

from __future__ import annotations

from collections.abc import Sequence
from types import MappingProxyType
from typing import ClassVar, NamedTuple

import torch
from torch.fx.experimental.proxy_tensor import get_proxy_mode

from .generalized import shift

__all__ = [
    "Euler",
    "ExponentialEuler",
    "INTEGRATORS",
    "Integrator",
    "LinearlyImplicitEuler",
    "get_integrator",
    "per_agent_hessian",
    "shift_matrix",
]


class Integrator:
    """One step of the belief flow. Subclasses set :attr:`name` and implement :meth:`step`."""

    name: ClassVar[str]

    def step(
        self,
        free_energy: torch.Tensor,
        beliefs: Sequence[torch.Tensor],
        rates: Sequence[float],
        others: Sequence[torch.Tensor],
        dt: float,
    ) -> tuple[list[torch.Tensor], list[torch.Tensor | None]]:
        """The beliefs after one step ``dt``, and ``∂F/∂y`` for each ``y`` of ``others``.

        Args:
            free_energy: ``F (B,)``, computed (with its graph) from ``beliefs`` and ``others``.
            beliefs: the leaves ``F`` was computed from, each ``(B, K, *S)`` (a unit's ``μ̃ₓ`` or ``μ̃ᵥ``).
            rates: ``R`` for each tensor of ``beliefs`` (1 for states, the unit's ``cause_rate`` for causes).
            others: more leaves whose gradient is wanted (not stepped).
            dt: the step ``δ``.

        Returns:
            ``(new beliefs, detached, in order; gradients of others, None where F does not depend on one)``.
        """
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class Euler(Integrator):
    """The paper's explicit step ``μ̃ ← μ̃ + δ (D μ̃ − R ∂F/∂μ̃)`` (``eq:hidden_update``, ``eq:v_update``)."""

    name = "euler"

    def step(self, free_energy, beliefs, rates, others, dt):
        grads = list(torch.autograd.grad(free_energy.sum(), [*beliefs, *others], allow_unused=True))
        new = [_descend(mu, grad, dt, rate) for mu, grad, rate in zip(beliefs, grads[: len(beliefs)], rates, strict=True)]
        return new, grads[len(beliefs) :]


class LinearlyImplicitEuler(Integrator):
    r"""One linearly implicit (Rosenbrock–Euler) step of the gradient, per agent:

        Δμ = δ (I + δ R H₊)⁻¹ (D μ̃ − R ∂F/∂μ̃)

    over the agent's beliefs flattened into one vector of ``N`` entries (every unit's states and causes).
    ``H`` is the agent's ``(N, N)`` block of the Hessian of ``Σ_b F_b`` (:func:`per_agent_hessian`);
    the eigenvalues of ``R^½ H R^½`` are clamped at zero (``H₊``), so the step contracts every stiff mode
    and amplifies a direction of negative curvature no more than an explicit step does. The shift ``D μ̃``
    (the path's own motion) stays explicit. For a quadratic ``F`` of one order (no shift) it is backward
    Euler of the gradient flow, stable at any step; where ``δ H`` is small it is the Euler step.

    A step costs ``N`` Hessian-vector products (one batched backward pass) and a ``(B, N, N)``
    eigendecomposition. It runs eagerly only: traced for :meth:`~pcaif.Agent.compile_update` it raises
    ``NotImplementedError``, and the compiled update then runs eagerly after one warning.

    Args:
        hessian_every: recompute ``H`` every this many steps and reuse its eigendecomposition in between
            (the gradient is always new). 1, the default, keeps the update a pure function; more makes
            this object hold the last ``H``, dropped when the beliefs' shapes or the rates change (not by
            :meth:`~pcaif.Agent.reset`: call :meth:`forget`), so that an :meth:`~pcaif.Agent.update`
            call advances it.

    Raises:
        ValueError: ``hessian_every`` is not an integer >= 1.
    """

    name = "implicit"

    def __init__(self, hessian_every: int = 1):
        if isinstance(hessian_every, bool) or not isinstance(hessian_every, int) or hessian_every < 1:
            raise ValueError(f"integrator 'implicit': hessian_every must be an integer >= 1, got {hessian_every!r}")
        self.hessian_every = hessian_every
        self._last: _Curvature | None = None

    def forget(self) -> None:
        """Drop the kept ``H`` (with ``hessian_every > 1``): the next step computes it."""
        self._last = None

    def step(self, free_energy, beliefs, rates, others, dt):
        _refuse_tracing(self.name)
        n, key = len(beliefs), (tuple([(mu.shape, mu.dtype, mu.device) for mu in beliefs]), tuple(rates), dt)
        last = self._last if self._last is not None and self._last.key == key else None
        fresh = last is None or last.age + 1 >= self.hessian_every
        grads = torch.autograd.grad(free_energy.sum(), [*beliefs, *others], allow_unused=True, create_graph=fresh)
        belief_grads = [torch.zeros_like(mu) if g is None else g for mu, g in zip(beliefs, grads[:n], strict=True)]
        root = _flatten([torch.full_like(mu[:1], r**0.5) for mu, r in zip(beliefs, rates, strict=True)])[0]  # (N,): √R
        if fresh:  # R^½ H R^½: symmetric, with the eigenvalues of R H
            hessian = _finite(per_agent_hessian(belief_grads, beliefs).detach())
            last = _Curvature(key, 0, self._propagator(root[:, None] * hessian * root, beliefs, dt))
        else:
            last = last._replace(age=last.age + 1)
        self._last = last if self.hessian_every > 1 else None
        force = _flatten([shift(mu) - r * g for mu, g, r in zip(beliefs, belief_grads, rates, strict=True)]).detach()  # (B, N)
        delta = dt * root * self._propagate(last.operator, force / root, dt)
        steps = delta.split([mu[0].numel() for mu in beliefs], dim=1)
        new = [(mu + d.reshape(mu.shape)).detach() for mu, d in zip(beliefs, steps, strict=True)]
        return new, [None if g is None else g.detach() for g in grads[n:]]

    def _propagator(self, hessian: torch.Tensor, beliefs: Sequence[torch.Tensor], dt: float) -> tuple[torch.Tensor, ...]:
        """What :meth:`_propagate` needs from ``R^½ H R^½`` ``(B, N, N)``: its clamped eigendecomposition."""
        return _clamped_eigh(hessian)

    def _propagate(self, operator: tuple[torch.Tensor, ...], force: torch.Tensor, dt: float) -> torch.Tensor:
        """``(I + δ R^½ H₊ R^½)⁻¹ f`` for the scaled force ``f = R^-½ (D μ̃ − R ∂F/∂μ̃)`` ``(B, N)``."""
        return _damped_solve(*operator, force, dt)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(hessian_every={self.hessian_every})"


class ExponentialEuler(LinearlyImplicitEuler):
    r"""One exponential (Rosenbrock) Euler step of the whole flow, per agent:

        Δμ = δ φ₁(δ J) (D μ̃ − R ∂F/∂μ̃),   J = D − R H₊,   φ₁(Z) = Σₖ Zᵏ / (k + 1)!

    ``J`` is the Jacobian of the flow linearised at the beliefs, the shift included, with the Hessian's
    negative eigenvalues clamped as in :class:`LinearlyImplicitEuler`. Where ``F`` is quadratic (a linear
    flow) the step is the flow's exact solution over ``δ``, whatever the stiffness: the limit of Euler
    substeps, without them. The linearly implicit step instead treats ``D`` as constant over the step and
    damps every mode by ``1 / (1 + δλ)`` instead of ``e^{−δλ}``, so a path that moves (a moving target,
    a commanded velocity) lags the exact flow by up to a step of its motion at each level it passes.

    ``φ₁(δ J)`` is the top-right block of the matrix exponential of ``[[δ J, I], [0, 0]]`` (``(B, 2N, 2N)``),
    computed with the Hessian (every ``hessian_every`` steps) and then applied to each step's force.
    Same cost otherwise, same fixed points, same refusal to be traced.
    """

    name = "exponential"

    def _propagator(self, hessian, beliefs, dt):
        curvature, basis = _clamped_eigh(hessian)
        jacobian = dt * (shift_matrix(beliefs).to(hessian) - basis @ (curvature.unsqueeze(-1) * basis.mT))  # δ J (B, N, N)
        batch, n = jacobian.shape[:2]
        augmented = jacobian.new_zeros(batch, 2 * n, 2 * n)
        augmented[:, :n, :n] = jacobian
        augmented[:, :n, n:] = torch.eye(n, dtype=jacobian.dtype, device=jacobian.device)
        return (torch.linalg.matrix_exp(augmented)[:, :n, n:],)  # φ₁(δ J)

    def _propagate(self, operator, force, dt):
        return (operator[0] @ force.unsqueeze(-1)).squeeze(-1)


def shift_matrix(beliefs: Sequence[torch.Tensor]) -> torch.Tensor:
    """``D`` on one agent's flattened beliefs ``(N, N)``: order ``k + 1`` of each tensor ``(B, K, *S)`` onto order ``k``."""
    blocks = []
    for mu in beliefs:
        orders, size = mu.shape[1], mu[0, 0].numel()
        up = torch.diag(torch.ones(orders - 1, dtype=mu.dtype, device=mu.device), 1)
        blocks.append(torch.kron(up, torch.eye(size, dtype=mu.dtype, device=mu.device)))
    return torch.block_diag(*blocks)


class _Curvature(NamedTuple):
    """What an integrator keeps of ``R^½ H R^½`` for beliefs of ``key``, computed ``age`` steps ago."""

    key: tuple
    age: int
    operator: tuple  #: the integrator's ``_propagator``: ``(eigenvalues clamped at 0 (B, N), eigenvectors (B, N, N))`` or ``(φ₁ (B, N, N),)``


def per_agent_hessian(grads: Sequence[torch.Tensor], beliefs: Sequence[torch.Tensor]) -> torch.Tensor:
    """Each agent's block of the Hessian of ``Σ_b F_b`` with respect to its flattened beliefs, symmetrised.

    The agents never interact, so the Hessian is block diagonal and ``N`` Hessian-vector products, each
    with the same one-hot tangent for every agent, give all ``B`` blocks (one backward pass, batched).

    Args:
        grads: ``∂(Σ_b F_b)/∂μ`` for each tensor of ``beliefs``, computed with ``create_graph=True``.
        beliefs: the leaves, each ``(B, *)``.

    Returns:
        ``(B, N, N)``, ``N`` the entries of one agent's beliefs.
    """
    flat = _flatten(grads)  # (B, N)
    batch, n = flat.shape
    if not flat.requires_grad:  # F is linear in the beliefs
        return flat.new_zeros(batch, n, n)
    tangents = torch.eye(n, dtype=flat.dtype, device=flat.device).unsqueeze(1).expand(n, batch, n)  # (N, B, N)
    rows = torch.autograd.grad(flat, list(beliefs), grad_outputs=tangents, is_grads_batched=True, allow_unused=True)
    rows = [mu.new_zeros(n, *mu.shape) if r is None else r for r, mu in zip(rows, beliefs, strict=True)]
    hessian = torch.cat([r.reshape(n, batch, -1) for r in rows], dim=2).transpose(0, 1)  # (B, N, N): row i of each block
    return 0.5 * (hessian + hessian.transpose(1, 2))


def _finite(hessian: torch.Tensor) -> torch.Tensor:
    """``hessian`` with its non-finite entries set to 0: where autograd cannot give a second derivative (a
    norm's at zero, which a converged attractor reaches exactly) the step takes no curvature, as Euler's."""
    return torch.where(torch.isfinite(hessian), hessian, torch.zeros_like(hessian))


def _clamped_eigh(matrix: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """``(eigenvalues clamped at 0 (B, N), eigenvectors (B, N, N))`` of symmetric ``matrix`` ``(B, N, N)``."""
    curvature, basis = torch.linalg.eigh(matrix)
    return curvature.clamp(min=0), basis


def _damped_solve(curvature: torch.Tensor, basis: torch.Tensor, rhs: torch.Tensor, dt: float) -> torch.Tensor:
    """``(I + dt M)⁻¹ rhs`` for ``M = Q diag(λ) Qᵀ`` given as ``λ`` ``(B, N)`` and ``Q`` ``(B, N, N)``: ``(B, N)``."""
    coefficients = (basis.mT @ rhs.unsqueeze(-1)).squeeze(-1) / (1 + dt * curvature)
    return (basis @ coefficients.unsqueeze(-1)).squeeze(-1)


def _refuse_tracing(name: str) -> None:
    """Raise inside ``make_fx`` or ``torch.compile`` (:meth:`~pcaif.Agent.compile_update`): the batched
    Hessian-vector products do not trace, and unrolled into one product a column they make a graph that
    inductor fails on (``RecursionError`` for an IE arm of 3 links)."""
    if get_proxy_mode() is not None or torch.compiler.is_compiling():
        raise NotImplementedError(
            f"integrator '{name}' cannot be traced or compiled (compile_update): use the eager update, "
            "or integrator 'euler' with substeps for a compiled one"
        )


def _flatten(tensors: Sequence[torch.Tensor]) -> torch.Tensor:
    """Each agent's entries of ``tensors`` ``(B, *)`` in one row: ``(B, N)``."""
    return torch.cat([t.reshape(t.shape[0], -1) for t in tensors], dim=1)


def _descend(mu: torch.Tensor, grad: torch.Tensor | None, dt: float, rate: float = 1.0) -> torch.Tensor:
    """``μ̃ + dt (D μ̃ − rate ∂F/∂μ̃)``, detached (``grad=None``: ``F`` does not depend on ``μ̃``).

    Written as ``μ̃ − dt rate ∂F/∂μ̃``, then ``dt μ⁽ᵏ⁺¹⁾`` added to each order ``k`` (the shift): three tensor ops
    instead of seven."""
    with torch.no_grad():
        mu = mu.detach()
        new = mu.clone() if grad is None else torch.add(mu, grad, alpha=-dt * rate)
        if mu.shape[1] > 1:
            new[:, :-1].add_(mu[:, 1:], alpha=dt)
    return new


#: the integrators by name (read-only)
INTEGRATORS: MappingProxyType[str, type[Integrator]] = MappingProxyType(
    {c.name: c for c in (Euler, ExponentialEuler, LinearlyImplicitEuler)}
)


def get_integrator(integrator: str | Integrator) -> Integrator:
    """The integrator named ``integrator`` (a key of :data:`INTEGRATORS`), or ``integrator`` itself.

    Raises:
        ValueError: an unknown name (the message lists the valid ones), or neither a name nor an :class:`Integrator`.
    """
    if isinstance(integrator, Integrator):
        return integrator
    if isinstance(integrator, str) and integrator in INTEGRATORS:
        return INTEGRATORS[integrator]()
    raise ValueError(f"integrator must be one of {sorted(INTEGRATORS)} or an Integrator, got {integrator!r}")
