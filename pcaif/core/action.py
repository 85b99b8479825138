"""Action maps: the reflex arcs that turn proprioceptive prediction errors into motor commands."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from .precision import as_float_tensor

__all__ = ["ActionMap", "LinearActionMap", "TorqueActionMap"]


class ActionMap(nn.Module):
    r"""Base class: ``∂F/∂a = (∂õ_p/∂a)ᵀ ∂F/∂õ_p`` for one modality of one unit (``eq:motor``).

    The agent differentiates the free energy with respect to the observation ``õ_p`` itself
    (``∂F/∂õ_p = Π_p ε_p``) and asks the action map for the chain rule, so the model never sees the
    plant's internals: only the assumed sensitivity of the sensation to the command.

    Subclasses implement :meth:`vjp`; ``unit`` and ``modality`` name the proprioceptive likelihood.

    Commands respect the actuator's ``limits`` (a bound ``|a| ≤ limit``, per command or one for all): the
    new command is clipped after its update, so the command itself is the integrator's state and it does
    not wind up against the bound (the next error moves it back from the bound at once).
    """

    def __init__(self, unit: str, modality: str, action_dim: int, limits: float | Sequence[float] | None = None):
        super().__init__()
        self.unit, self.modality, self.action_dim = unit, modality, action_dim
        bound = None if limits is None else as_float_tensor(limits)
        if bound is not None and (bound.dim() > 1 or not bool((bound > 0).all()) or bound.numel() not in (1, action_dim)):
            raise ValueError(f"action map '{unit}/{modality}': limits must be > 0, one or {action_dim} of them, got {limits}")
        self.register_buffer("limits", bound)

    def vjp(self, action: torch.Tensor, grad_obs: torch.Tensor) -> torch.Tensor:
        """``(∂õ/∂a)ᵀ grad_obs``: ``grad_obs`` is ``(B, Ko, *O)``, the result ``(B, A)``."""
        raise NotImplementedError

    def update(self, action: torch.Tensor, grad_obs: torch.Tensor, dt_action: float, beliefs) -> torch.Tensor:
        """The new command: ``a ← clip(a − Δt_a (∂õ/∂a)ᵀ ∂F/∂õ)`` (``eq:motor``), clipped to ``limits``.

        ``beliefs`` are every unit's beliefs after the step, for maps whose command also depends on them
        (:class:`TorqueActionMap`)."""
        new = action - dt_action * self.vjp(action, grad_obs)
        return new if self.limits is None else torch.maximum(torch.minimum(new, self.limits), -self.limits)


class LinearActionMap(ActionMap):
    r"""``õ⁽ᵏ⁾ ≈ Jₖ a``: a constant sensitivity for each observed order.

    For velocity-controlled joints observed as angles and velocities, ``o_{t+1} = o_t + Δt a`` and
    ``o' = a``, so ``jacobian = [Δt, 1]``: the angle error gives the integral action and the velocity
    error damps it.

    Args:
        jacobian: one entry per order, each a scalar (times the identity) or an ``(O, A)`` matrix.
    """

    def __init__(
        self,
        unit: str,
        modality: str,
        action_dim: int,
        jacobian: Sequence[float | torch.Tensor],
        limits: float | Sequence[float] | None = None,
    ):
        super().__init__(unit, modality, action_dim, limits)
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


class TorqueActionMap(ActionMap):
    r"""The reflex arc of torque-driven joints, ``I θ̈ = g a − b θ̇``, observed as angles and velocities.

    A torque sets an acceleration, so the reflex acts through the believed acceleration (the intrinsic
    unit's third order ``μ''``): the joint is asked for

    ``α = μ'' + 2 ω e' + κ ω² e``, with ``[e, e'] = −Π_p⁻¹ ∂F/∂õ_p`` (for an identity ``g_p``, ``e = μ − o``),

    the believed acceleration plus a correction of the velocity error within ``response_steps`` plant steps
    (``ω = 1 / (response_steps Δt)``), and the command is its inverse dynamics ``a = (I α + b o') / g``
    (``o' = μ' − e'`` the observed velocity), clipped to ``limits``. The errors come from the same gradient
    ``∂F/∂õ_p`` as ``eq:motor``'s, divided by their precision ``Π_p``, so the motor gain ``ω`` is its own
    setting and not a perceptual precision. The command is recomputed every step, not integrated: it cannot
    wind up against a torque limit.

    The position error enters with ``κ = position_gain`` (0 by default): the joint follows the believed
    *motion*, and the believed angle is kept at the observed one by proprioception. With ``κ = 1`` the
    correction is a critically damped PD toward the believed angle, which brakes the arm whenever the
    belief lags it (as it does while an intention accelerates the belief).

    ``inertia``, ``damping`` and ``gear`` are the plant's, as declared; with ``learnable`` they are
    parameters (inertia and gear log-parameterised, so they stay > 0).

    Args:
        unit, modality: the proprioceptive likelihood (its states need 3 orders).
        joints: number of joints ``J``.
        dt: plant step in the agent's time units.
        precision: ``Π_p`` of the angle and the velocity observation (``(2,)`` or ``(2, J)``).
        inertia, damping, gear: ``(J,)`` or scalars, in the agent's time units.
        limits: bound of ``|a|`` (``None``: none).
        response_steps: plant steps in which an error is corrected (``ω = 1 / (response_steps dt)``).
        position_gain: ``κ``, the weight of the angle error.
    """

    def __init__(
        self,
        unit: str,
        modality: str,
        joints: int,
        *,
        dt: float,
        precision: Sequence[float] | torch.Tensor,
        inertia: float | Sequence[float] = 1.0,
        damping: float | Sequence[float] = 0.0,
        gear: float | Sequence[float] = 1.0,
        limits: float | Sequence[float] | None = 1.0,
        response_steps: float = 2.0,
        position_gain: float = 0.0,
        learnable: bool = False,
    ):
        super().__init__(unit, modality, joints, limits)
        if not position_gain >= 0:
            raise ValueError(f"torque action map '{unit}/{modality}': position_gain must be >= 0, got {position_gain}")
        self.position_gain = position_gain
        if not dt > 0 or not response_steps > 0:
            raise ValueError(f"torque action map '{unit}/{modality}': dt and response_steps must be > 0, got {dt}, {response_steps}")
        pi = as_float_tensor(precision)
        if pi.shape[:1] != (2,) or not bool((pi > 0).all()) or not bool(torch.isfinite(pi).all()):
            raise ValueError(f"torque action map '{unit}/{modality}': precision must be (2,) or (2, J), > 0, got {precision}")
        self.register_buffer("precision", pi.reshape(2, -1).expand(2, joints).clone())
        self.dt, self.omega = dt, 1.0 / (response_steps * dt)
        values = {}
        for name, value, positive in (("inertia", inertia, True), ("damping", damping, False), ("gear", gear, True)):
            t = as_float_tensor(value).expand(joints).clone()
            bad = (t <= 0) if positive else (t < 0)
            if not bool(torch.isfinite(t).all()) or bool(bad.any()):
                raise ValueError(f"torque action map '{unit}/{modality}': {name} must be {'> 0' if positive else '>= 0'}, got {value}")
            values[name] = t
        params = {"log_inertia": values["inertia"].log(), "log_gear": values["gear"].log(), "damping": values["damping"]}
        for name, t in params.items():
            if learnable:
                setattr(self, name, nn.Parameter(t))
            else:
                self.register_buffer(name, t)

    @property
    def inertia(self) -> torch.Tensor:
        return self.log_inertia.exp()

    @property
    def gear(self) -> torch.Tensor:
        return self.log_gear.exp()

    def jacobian(self) -> torch.Tensor:
        """``(2, J)``: ``∂θ/∂a`` and ``∂θ̇/∂a`` over one plant step (semi-implicit Euler)."""
        per_step = self.dt * self.gear / self.inertia
        return torch.stack([self.dt * per_step, per_step])

    def vjp(self, action: torch.Tensor, grad_obs: torch.Tensor) -> torch.Tensor:
        """``(∂õ/∂a)ᵀ grad_obs`` over one plant step; for analysis (the command is :meth:`update`'s)."""
        return (self.jacobian()[: grad_obs.shape[1]].to(grad_obs) * self._per_joint(grad_obs)).sum(1)

    def _per_joint(self, grad_obs: torch.Tensor) -> torch.Tensor:
        if grad_obs.shape[1] != 2 or grad_obs[0, 0].numel() != self.action_dim:
            raise ValueError(
                f"torque action map '{self.unit}/{self.modality}': needs the gradients of angles and velocities "
                f"(B, 2, {self.action_dim}), got {tuple(grad_obs.shape)}"
            )
        return grad_obs.reshape(grad_obs.shape[0], 2, -1)

    def inverse_dynamics(self, acceleration: torch.Tensor, velocity: torch.Tensor) -> torch.Tensor:
        """``a = (I α + b θ̇) / g``, unclipped: ``(B, J)``, ``(B, J)`` → ``(B, J)``."""
        return (self.inertia.to(acceleration) * acceleration + self.damping.to(acceleration) * velocity) / self.gear.to(acceleration)

    def update(self, action, grad_obs, dt_action, beliefs):
        mu = beliefs[self.unit][0]  # (B, K, E, J) or (B, K, J)
        if mu.shape[1] < 3:
            raise ValueError(f"torque action map: unit '{self.unit}' needs 3 orders (angle, velocity, acceleration), has {mu.shape[1]}")
        mu = mu[:, :, 0] if mu.dim() == 4 else mu
        err = -self._per_joint(grad_obs) / self.precision.to(grad_obs)  # (B, 2, J): [μ − o, μ' − o']
        accel = mu[:, 2] + 2 * self.omega * err[:, 1] + self.position_gain * self.omega**2 * err[:, 0]
        command = self.inverse_dynamics(accel, mu[:, 1] - err[:, 1])
        return command if self.limits is None else torch.maximum(torch.minimum(command, self.limits), -self.limits)
