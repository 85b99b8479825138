"""The basic unit: beliefs over a path of hidden states (and hidden causes) and its energy terms."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence

import torch
from torch import nn
from torch.func import jvp

from .buffers import ResizableBuffers
from .errors import check_shape
from .generalized import shift, shift_by
from .precision import Precision, as_float_tensor

__all__ = [
    "Unit",
    "Likelihood",
    "Prior",
    "Constraint",
    "Beliefs",
    "flatten_beliefs",
    "generalized_prediction",
    "input_label",
    "unflatten_beliefs",
]

#: ``{unit name: (mu_x (B, K, *S), mu_v (B, Kv, *C) or None)}``
Beliefs = dict[str, tuple[torch.Tensor, torch.Tensor | None]]


def flatten_beliefs(beliefs: Beliefs) -> tuple[list[torch.Tensor], tuple[tuple[str, bool], ...]]:
    """The belief tensors in order (``μ̃ₓ`` then ``μ̃ᵥ`` when a unit has one) and the structure
    ``((unit, has causes), ...)`` that :func:`unflatten_beliefs` rebuilds them from."""
    flat, structure = [], []
    for name, (mu_x, mu_v) in beliefs.items():
        flat.append(mu_x)
        if mu_v is not None:
            flat.append(mu_v)
        structure.append((name, mu_v is not None))
    return flat, tuple(structure)


def unflatten_beliefs(tensors: Iterator[torch.Tensor], structure: tuple[tuple[str, bool], ...]) -> Beliefs:
    """The beliefs of :func:`flatten_beliefs`, taking their tensors from the iterator ``tensors``."""
    return {name: (next(tensors), next(tensors) if has_v else None) for name, has_v in structure}


def input_label(unit: str, key: str) -> str:
    """How errors name the input ``key`` of ``unit``."""
    return f"unit '{unit}', input '{key}'"


#: ``g(x, v)`` or ``f(x, v)``: ``x`` is the 0th order ``(B, *S)``, ``v`` the whole cause path or None.
StateFn = Callable[[torch.Tensor, torch.Tensor | None], torch.Tensor]


def generalized_prediction(
    fn: StateFn, mu_x: torch.Tensor, mu_v: torch.Tensor | None, orders: int, linear: bool = False, window: int | None = None
):
    r"""Predictions of ``fn`` for the first ``orders`` temporal orders, under local linearity.

    Order 0 is ``fn(x, ṽ)``; order ``k ≥ 1`` is the directional derivative
    ``∂ₓfn · x⁽ᵏ⁾ + ∂ᵥfn · Dᵏṽ`` (computed with ``torch.func.jvp``, so ``fn`` may be any
    differentiable callable).

    With ``window = n``, ``fn`` reads the first ``n`` orders of the path, ``x = μ̃ₓ[:, :n]``, and order ``k``
    is its derivative along ``μ̃ₓ[:, k:k+n]``: the predictions of an ``n``-th order equation
    ``x⁽ⁿ⁾ = f(x, …, x⁽ⁿ⁻¹⁾, ṽ)`` (a second-order one reads the angle and the velocity, and predicts the
    acceleration).

    Args:
        fn: ``fn(x (B, *S), v (B, Kv, *C) | None) -> (B, *O)``, or ``x (B, n, *S)`` with a ``window``.
        mu_x: state path ``(B, K, *S)`` with ``K ≥ orders`` (``K ≥ orders + n − 1`` with a window).
        mu_v: cause path ``(B, Kv, *C)`` or ``None``.
        orders: number of orders to predict.
        linear: ``fn`` is linear (no offset), so order ``k`` is ``fn(x⁽ᵏ⁾, Dᵏṽ)`` and needs no jvp.
        window: ``n``, the orders ``fn`` reads; ``None`` is the 0th order alone, unstacked.

    Returns:
        ``(B, orders, *O)``.
    """

    def path(k):
        return mu_x[:, k] if window is None else mu_x[:, k : k + window]

    x0 = path(0)
    out = [fn(x0, mu_v)]
    for k in range(1, orders):
        if linear:
            tangent = fn(path(k), None if mu_v is None else shift_by(mu_v, k))
        elif mu_v is None:
            _, tangent = jvp(lambda x: fn(x, None), (x0,), (path(k),))
        else:
            _, tangent = jvp(fn, (x0, mu_v), (path(k), shift_by(mu_v, k)))
        out.append(tangent)
    return out[0].unsqueeze(1) if orders == 1 else torch.stack(out, dim=1)  # one order: a view, not a copy


class Likelihood(nn.Module):
    """One sensory modality ``o = g(x, v) + w`` with precision ``Π_o``.

    Args:
        g: prediction ``g(x (B, *S), v (B, Kv, *C) | None) -> (B, *O)``; any differentiable callable
            or module (a module's parameters become learnable parameters of the agent).
        precision: ``Π_o``; it may give each order its own value with a leading order axis.
        linear: declare ``g`` linear without offset (a selection, a fixed matrix): higher orders are
            then ``g(x⁽ᵏ⁾, Dᵏṽ)`` instead of a jvp. Only a speed-up; the result is the same.
    """

    def __init__(self, g: StateFn, precision: Precision, linear: bool = False):
        super().__init__()
        self.g = g
        self.precision = precision
        self.linear = linear


class Prior(nn.Module):
    """A Gaussian prior ``η`` over the 0th order(s) of a belief, with precision ``Π_η``.

    Args:
        precision: ``Π_η``.
        mean: where ``η`` comes from: ``None`` reads it from the inputs of each step (key ``eta_x`` or
            ``eta_v`` of the unit), a tensor fixes it, and a callable ``mean(beliefs) -> (B, …)`` computes it
            from the agent's beliefs, so that errors flow both ways between units (a hierarchical link).
            A mean with a leading order axis ``(B, K', …)`` constrains the first ``K'`` orders.
    """

    def __init__(self, precision: Precision, mean: torch.Tensor | Callable[[Beliefs], torch.Tensor] | None = None):
        super().__init__()
        self.precision = precision
        self.link = mean if callable(mean) else None
        self.register_buffer("fixed", None if mean is None or callable(mean) else torch.as_tensor(mean))


class Constraint(nn.Module):
    r"""A prior that a function of the beliefs is zero: ``ε_c = c(beliefs)``, with precision ``Π_c``.

    For constraints that are not a mean for the unit's own states: a body that stays out of an obstacle
    (``c`` = how deep each link is inside it), a distance that should be kept. Its term ``con_<name>``,
    ``½ ε_cᵀ Π_c ε_c − ½ log|Π_c|``, is differentiated with the others, so its gradient reaches every
    belief ``c`` reads, in any unit.

    With ``orders = 2`` the constraint also holds in motion: ``ε_c' = ċ``, the derivative of ``c`` along
    the beliefs' own paths (``∂c/∂μ̃ · Dμ̃``, by ``torch.func.jvp``), is a second error. Where ``c`` is
    active it stops the velocity beliefs that would deepen it, not only the positions; the motor
    commands follow those velocities, so without it a constrained posture can be left behind by a
    moving body.

    Args:
        fn: ``c(beliefs) -> (B, …)`` (every unit's beliefs, as for a linked :class:`Prior`); it should
            read the 0th orders only.
        precision: ``Π_c``; with two orders it may give each order its own value, ``(2, …)``.
        orders: 1 or 2.
    """

    def __init__(self, fn: Callable[[Beliefs], torch.Tensor], precision: Precision, orders: int = 1):
        super().__init__()
        if orders not in (1, 2):
            raise ValueError(f"constraint: orders must be 1 or 2, got {orders}")
        self.fn, self.precision, self.orders = fn, precision, orders

    def error(self, beliefs: Beliefs) -> torch.Tensor:
        """``c`` ``(B, …)``, or ``[c, ċ]`` ``(B, 2, …)`` with two orders."""
        if self.orders == 1:
            return self.fn(beliefs)
        keys = [(n, i) for n, pair in beliefs.items() for i, t in enumerate(pair) if t is not None]

        def fn(*paths):
            rebuilt = {n: list(pair) for n, pair in beliefs.items()}
            for (n, i), path in zip(keys, paths, strict=True):
                rebuilt[n][i] = path
            return self.fn({n: tuple(pair) for n, pair in rebuilt.items()})

        paths = tuple(beliefs[n][i] for n, i in keys)
        c, dc = jvp(fn, paths, tuple(shift(p) for p in paths))
        return torch.stack([c, dc], dim=1)


class Unit(ResizableBuffers):
    r"""A continuous-time unit: beliefs over a path of hidden states ``μ̃ₓ`` and, optionally, hidden causes ``μ̃ᵥ``.

    The unit contributes named energy terms ``½ εᵀΠε − ½ log|Π|`` per batch element (``eq:pred_error``):

    * ``prior_x``: ``ε_η,x = μₓ − ηₓ``; ``prior_v``: ``ε_η,v = μᵥ − ηᵥ``;
    * ``lik_<modality>``: ``ε_o = o − g(μₓ, μ̃ᵥ)`` for every order the observation carries;
    * ``dynamics``: ``εₓ⁽ᵏ⁾ = μₓ⁽ᵏ⁺¹⁾ − f⁽ᵏ⁾(μₓ, μ̃ᵥ)`` for ``k < K − 1`` (``eq:eps_x``); for dynamics of order
      ``n`` (``dynamics.order = n``, e.g. 2: an acceleration from the angle and the velocity),
      ``εₓ⁽ᵏ⁾ = μₓ⁽ᵏ⁺ⁿ⁾ − f⁽ᵏ⁾(μₓ, …, μₓ⁽ⁿ⁻¹⁾, μ̃ᵥ)`` for ``k < K − n``: the lower orders are the state itself;
    * ``con_<name>``: ``ε_c = c(beliefs)`` for every :class:`Constraint`.

    The :class:`~pcaif.Agent` differentiates the sum of all terms to update the beliefs
    (``eq:hidden_update``, ``eq:v_update``).

    Args:
        name: unit name, used for its terms and in error messages.
        state_shape: shape ``S`` of one order of the hidden states (e.g. ``(entities, joints)``).
        orders: number ``K ≥ 1`` of temporal orders of the states.
        init_state: initial 0th order, broadcastable to ``S`` (higher orders start at 0). Default zeros.
        dynamics: ``f(x, v) -> (B, *S)``; ``None`` leaves the higher orders free. A callable with an attribute
            ``order = n > 1`` is an ``n``-th order equation: it takes ``x (B, n, *S)``, the first ``n`` orders, and
            returns the ``n``-th (:func:`generalized_prediction` with ``window = n``). An attribute ``window = n + 1``
            makes it read the ``n``-th order too, as an input read as given (e.g. a target's believed velocity fed
            forward into a first-order equation); the default is ``window = order``.
        dynamics_precision: ``Πₓ`` (required with ``dynamics``).
        likelihoods: ``{modality: Likelihood}``.
        prior_x, prior_v: optional :class:`Prior` over states and causes.
        constraints: ``{name: Constraint}``, priors that functions of the beliefs are zero.
        cause_shape: shape ``C`` of the hidden causes; ``None`` for a unit without causes.
        cause_orders: ``Kv ≥ 1``; ``Kv = 1`` is the static update of ``eq:v_update``, more orders make the
            cause a path that is updated like the states.
        init_cause: initial 0th order of the causes: ``C``, or ``(B, *C)`` (``B = batch_size``) for one per agent.
        cause_rate: scale of the gradient step of the causes (a time constant: the cause descends
            ``cause_rate`` times as fast as the states; the path's own motion ``D μ̃ᵥ`` is not scaled). Stiff causes, e.g. gains of large attractors,
            need a rate below 1 to stay stable at a given ``dt``.
        batch_size: number of independent agents ``B``.
    """

    _resizable = ("mu_x", "mu_v", "init_cause")

    def __init__(
        self,
        name: str,
        state_shape: Sequence[int],
        *,
        orders: int = 2,
        init_state: torch.Tensor | float | None = None,
        dynamics: StateFn | None = None,
        dynamics_precision: Precision | None = None,
        likelihoods: Mapping[str, Likelihood] | None = None,
        prior_x: Prior | None = None,
        prior_v: Prior | None = None,
        constraints: Mapping[str, Constraint] | None = None,
        cause_shape: Sequence[int] | None = None,
        cause_orders: int = 1,
        init_cause: torch.Tensor | float | None = None,
        cause_rate: float = 1.0,
        batch_size: int = 1,
    ):
        super().__init__()
        if orders < 1 or cause_orders < 1:
            raise ValueError(f"unit '{name}': orders and cause_orders must be >= 1, got {orders}, {cause_orders}")
        for what, shape in (("state_shape", state_shape), ("cause_shape", cause_shape or ())):
            if any(size < 1 for size in shape):
                raise ValueError(f"unit '{name}': {what} {tuple(shape)} has an empty axis (every size must be >= 1)")
        dynamics_order = getattr(dynamics, "order", 1)
        if not isinstance(dynamics_order, int) or dynamics_order < 1:
            raise ValueError(f"unit '{name}': dynamics.order must be an integer >= 1, got {dynamics_order!r}")
        dynamics_window = getattr(dynamics, "window", dynamics_order)
        if dynamics_window not in (dynamics_order, dynamics_order + 1):
            raise ValueError(
                f"unit '{name}': dynamics.window must be dynamics.order or dynamics.order + 1, got {dynamics_window!r}"
            )
        if dynamics is not None and (orders < dynamics_order + 1 or dynamics_precision is None):
            raise ValueError(
                f"unit '{name}': dynamics of order {dynamics_order} need orders >= {dynamics_order + 1} and a "
                f"dynamics_precision, got orders {orders}"
            )
        if cause_rate <= 0:
            raise ValueError(f"unit '{name}': cause_rate must be > 0, got {cause_rate}")
        if prior_v is not None and cause_shape is None:
            raise ValueError(f"unit '{name}': prior_v given but the unit has no cause_shape")
        self.name = name
        self.state_shape = tuple(state_shape)
        self.orders = orders
        self.cause_shape = None if cause_shape is None else tuple(cause_shape)
        self.cause_orders = cause_orders
        self.cause_rate = cause_rate
        self.dynamics = dynamics
        self.dynamics_order = dynamics_order
        self.dynamics_window = dynamics_window
        self.dynamics_precision = dynamics_precision
        self.likelihoods = nn.ModuleDict(dict(likelihoods or {}))
        self.prior_x = prior_x
        self.prior_v = prior_v
        self.constraints = nn.ModuleDict(dict(constraints or {}))
        self.register_buffer("init_state", self._initial(init_state, self.state_shape, "init_state"))
        self.register_buffer("init_cause", None)
        if self.cause_shape is not None:
            per_agent = init_cause is not None and as_float_tensor(init_cause).dim() == len(self.cause_shape) + 1
            shape = (batch_size, *self.cause_shape) if per_agent else self.cause_shape
            self.init_cause = self._initial(init_cause, shape, "init_cause")
        self.register_buffer("mu_x", torch.empty(0))
        self.register_buffer("mu_v", None)
        self.reset(batch_size)

    def _initial(self, value, shape, field):
        value = torch.zeros(shape) if value is None else as_float_tensor(value)
        try:
            return value.expand(shape).clone()
        except RuntimeError:
            raise ValueError(f"unit '{self.name}': {field} of shape {tuple(value.shape)} does not fit {shape}") from None

    def reset(self, batch_size: int | None = None, init_state: torch.Tensor | None = None) -> None:
        """Set the beliefs to their initial values: 0th order from ``init_state`` (``(B, *S)`` or ``S``)."""
        b = self.batch_size if batch_size is None else batch_size
        self.check_reset(b)
        x0 = self.init_state if init_state is None else init_state.to(self.init_state)
        mu_x = torch.zeros((b, self.orders, *self.state_shape), dtype=x0.dtype, device=x0.device)
        mu_x[:, 0] = x0
        self.mu_x = mu_x
        if self.cause_shape is not None:
            mu_v = torch.zeros((b, self.cause_orders, *self.cause_shape), dtype=x0.dtype, device=x0.device)
            mu_v[:, 0] = self.init_cause
            self.mu_v = mu_v

    def check_reset(self, batch_size: int) -> None:
        """Raise before anything changes if the unit cannot be reset to ``batch_size`` agents."""
        if isinstance(batch_size, bool) or not isinstance(batch_size, int) or batch_size < 1:
            raise ValueError(f"unit '{self.name}': batch_size must be an integer >= 1, got {batch_size!r}")
        per_agent = self.init_cause is not None and self.init_cause.dim() > len(self.cause_shape)
        if per_agent and self.init_cause.shape[0] != batch_size:
            raise ValueError(
                f"unit '{self.name}': init_cause holds {self.init_cause.shape[0]} agents, cannot reset to {batch_size}"
            )

    @property
    def batch_size(self) -> int:
        return self.mu_x.shape[0] if self.mu_x.dim() > 0 else 1

    # ------------------------------------------------------------------ energy
    def _prior_mean(self, prior: Prior, key: str, inputs: Mapping, beliefs: Beliefs) -> torch.Tensor:
        if prior.link is not None:
            return prior.link(beliefs)
        if prior.fixed is not None:
            return prior.fixed.expand(self.batch_size, *prior.fixed.shape)
        if key not in inputs:
            raise ValueError(f"unit '{self.name}': prior needs input '{key}' but the step got {sorted(inputs)}")
        return inputs[key]

    def _prior_error(self, mu: torch.Tensor, eta: torch.Tensor, what: str) -> torch.Tensor:
        # eta is (B, *X) for the 0th order or (B, K', *X) for the first K' orders
        if eta.shape[1:] == mu.shape[2:]:
            return mu[:, 0] - eta
        if eta.dim() == mu.dim() and eta.shape[2:] == mu.shape[2:] and eta.shape[1] <= mu.shape[1]:
            return mu[:, : eta.shape[1]] - eta
        raise ValueError(f"unit '{self.name}': {what} of shape {tuple(eta.shape)} does not fit beliefs {tuple(mu.shape)}")

    def energy_terms(
        self, mu_x: torch.Tensor, mu_v: torch.Tensor | None, inputs: Mapping[str, torch.Tensor], beliefs: Beliefs
    ) -> dict[str, torch.Tensor]:
        """Named energies ``(B,)`` of this unit at the given beliefs, ``½ εᵀΠε − ½ log|Π|`` of each of :meth:`errors`."""
        return {name: precision.energy(eps) for name, (eps, precision) in self.errors(mu_x, mu_v, inputs, beliefs).items()}

    def errors(
        self, mu_x: torch.Tensor, mu_v: torch.Tensor | None, inputs: Mapping[str, torch.Tensor], beliefs: Beliefs
    ) -> dict[str, tuple[torch.Tensor, Precision]]:
        """Named prediction errors ``ε (B, *E)`` of this unit at the given beliefs, each with its precision.

        Args:
            mu_x: ``(B, K, *S)``; mu_v: ``(B, Kv, *C)`` or ``None``.
            inputs: ``{modality: o (B, Ko, *O)}`` and, for priors read from the inputs, ``eta_x``/``eta_v``.
            beliefs: every unit's beliefs, for linked priors.
        """
        errors = {}
        if self.prior_x is not None:
            eta = self._prior_mean(self.prior_x, "eta_x", inputs, beliefs)
            errors["prior_x"] = (self._prior_error(mu_x, eta, "eta_x"), self.prior_x.precision)
        if self.prior_v is not None:
            eta = self._prior_mean(self.prior_v, "eta_v", inputs, beliefs)
            errors["prior_v"] = (self._prior_error(mu_v, eta, "eta_v"), self.prior_v.precision)
        for modality, lik in self.likelihoods.items():
            errors[f"lik_{modality}"] = (self.observation_error(modality, mu_x, mu_v, inputs), lik.precision)
        if self.dynamics is not None:
            n, w = self.dynamics_order, self.dynamics_window
            f = generalized_prediction(self.dynamics, mu_x, mu_v, self.orders - n, window=None if w == 1 else w)
            errors["dynamics"] = (mu_x[:, n:] - f, self.dynamics_precision)  # (B, K-n, *S) errors
        for name, con in self.constraints.items():
            errors[f"con_{name}"] = (con.error(beliefs), con.precision)
        return errors

    def observation_error(self, modality: str, mu_x, mu_v, inputs) -> torch.Tensor:
        """``ε_o = o − g̃(μ̃)`` for every order of the observation, ``(B, Ko, *O)``."""
        if modality not in inputs:
            raise ValueError(f"unit '{self.name}': no observation for modality '{modality}' (got {sorted(inputs)})")
        obs = inputs[modality]
        if obs.dim() < 2 or obs.shape[1] > self.orders:
            raise ValueError(
                f"unit '{self.name}', modality '{modality}': observation must be (B, Ko, *O) with "
                f"1 <= Ko <= {self.orders} orders, got shape {tuple(obs.shape)}"
            )
        lik = self.likelihoods[modality]
        pred = generalized_prediction(lik.g, mu_x, mu_v, obs.shape[1], lik.linear)
        if pred.shape != obs.shape:
            raise ValueError(
                f"unit '{self.name}', modality '{modality}': observation shape {tuple(obs.shape)} "
                f"does not match the prediction {tuple(pred.shape)}"
            )
        return obs - pred

    def check_inputs(self, inputs: Mapping[str, torch.Tensor]) -> None:
        """Raise ``ValueError`` naming the field if an input is not a tensor ``(B, …)`` of the unit's batch size.

        NaN/Inf are not looked for here: :meth:`Agent.step <pcaif.Agent.step>` checks what it was given once.
        """
        batch = self.batch_size
        for key, value in inputs.items():
            if isinstance(value, torch.Tensor) and value.dim() > 0 and value.shape[0] == batch:
                continue  # the common case, without building the messages
            name = input_label(self.name, key)
            check_shape(name, value)
            check_shape(name, value, (batch,) + (None,) * (value.dim() - 1))
