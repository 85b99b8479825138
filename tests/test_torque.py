"""Torque-driven joints: the plant's step in closed form, the action map's plant model against finite
differences of the plant, its inverse dynamics against the plant, and its bad inputs."""

from __future__ import annotations

import math

import pytest
import torch
from common import EXACT, GRADCHECK, assert_close

from pcaif import TorqueActionMap
from pcaif.plants import TorqueArm

INERTIA, DAMPING, GEAR, DT = [0.7, 1.6], [0.3, 0.9], [1.0, 2.0], 0.3


def _arm(**kwargs) -> TorqueArm:
    return TorqueArm([1.0, 1.0], [10.0, 20.0], inertia=INERTIA, damping=DAMPING, gear=GEAR, dt=DT, batch_size=2, **kwargs)


def _map(**kwargs) -> TorqueActionMap:
    return TorqueActionMap(
        "arm", "proprio", 2, dt=DT, precision=[2.0, 0.5], inertia=INERTIA, damping=DAMPING, gear=GEAR, **kwargs
    )


def test_the_plant_steps_by_semi_implicit_euler():
    with torch.device("cpu"):
        torch.set_default_dtype(torch.float64)
        try:
            arm = _arm()
            arm.reset(0)
            theta, vel = arm.angles.clone(), torch.tensor([[0.2, -0.1], [0.0, 0.3]])
            arm.velocities = vel.clone()
            a = torch.tensor([[0.5, -0.2], [2.0, 0.1]])  # 2.0 is clipped to the limit 1
            arm.step(a)
            i, b, g = torch.tensor(INERTIA), torch.tensor(DAMPING), torch.tensor(GEAR)
            new_vel = vel + DT * (g * a.clamp(-1, 1) - b * vel) / i
            assert_close(arm.velocities, new_vel, EXACT)
            assert_close(arm.angles, theta + DT * new_vel, EXACT)
        finally:
            torch.set_default_dtype(torch.float32)


def test_the_maps_plant_model_is_the_plants_sensitivity_by_finite_differences():
    torch.set_default_dtype(torch.float64)
    try:
        arm, model = _arm(), _map()
        eps = GRADCHECK["eps"]
        jac = torch.zeros(2, 2)  # (order, joint)
        for j in range(2):
            outcomes = []
            for sign in (1, -1):
                arm.reset(0)
                a = torch.zeros(2, 2)
                a[:, j] = 0.3 + sign * eps
                arm.step(a)
                outcomes.append(torch.stack([arm.angles[0, j], arm.velocities[0, j]]))
            jac[:, j] = (outcomes[0] - outcomes[1]) / (2 * eps)
        assert_close(jac, model.jacobian(), {"rtol": GRADCHECK["rtol"], "atol": GRADCHECK["atol"]})
    finally:
        torch.set_default_dtype(torch.float32)


def test_inverse_dynamics_gives_the_plant_the_asked_acceleration():
    torch.set_default_dtype(torch.float64)
    try:
        arm, model = _arm(), _map()
        arm.reset(0)
        arm.velocities = torch.tensor([[0.2, -0.1], [0.05, 0.3]])
        wanted = torch.tensor([[0.1, -0.3], [0.25, 0.2]])
        before = arm.velocities.clone()
        arm.step(model.inverse_dynamics(wanted, before))
        assert_close((arm.velocities - before) / DT, wanted, EXACT)
    finally:
        torch.set_default_dtype(torch.float32)


class _Command(torch.nn.Module):
    def __init__(self, model: TorqueActionMap):
        super().__init__()
        self.model = model

    def forward(self, grad_obs, mu):
        return self.model.update(None, grad_obs, 1.0, {"arm": (mu, None)})


def test_the_command_is_differentiable_in_the_declared_constants_and_beliefs():
    """``gradcheck`` (finite differences, float64) of the unsaturated command w.r.t. the learnable plant
    constants, the beliefs and the observation gradient."""
    command = _Command(_map(learnable=True, limits=None).double())
    names = ["model.log_inertia", "model.damping", "model.log_gear"]
    params = tuple(dict(command.named_parameters())[n].detach().clone().requires_grad_() for n in names)

    def fn(log_inertia, damping, log_gear, grad_obs, mu):
        return torch.func.functional_call(
            command, dict(zip(names, (log_inertia, damping, log_gear), strict=True)), (grad_obs, mu)
        )

    grad_obs = torch.tensor([[[0.1, -0.2], [0.05, 0.02]]], dtype=torch.float64, requires_grad=True)
    mu = torch.randn(1, 3, 1, 2, dtype=torch.float64, generator=torch.Generator().manual_seed(0)).requires_grad_()
    assert torch.autograd.gradcheck(
        fn, (*params, grad_obs, mu), eps=GRADCHECK["eps"], atol=GRADCHECK["atol"], rtol=GRADCHECK["rtol"]
    )


def test_with_zero_errors_the_command_is_the_inverse_dynamics_of_the_believed_motion():
    model = _map(limits=None)
    mu = torch.zeros(1, 3, 1, 2)
    mu[:, 1, 0], mu[:, 2, 0] = torch.tensor([0.2, -0.1]), torch.tensor([0.05, 0.3])
    command = model.update(None, torch.zeros(1, 2, 2), 1.0, {"arm": (mu, None)})
    i, b, g = torch.tensor(INERTIA), torch.tensor(DAMPING), torch.tensor(GEAR)
    assert_close(command, ((i * mu[:, 2, 0] + b * mu[:, 1, 0]) / g), {"rtol": 1e-6, "atol": 1e-7})


def test_the_command_respects_the_torque_limit_without_memory():
    model = _map(limits=0.5)
    mu = torch.zeros(1, 3, 1, 2)
    mu[:, 2, 0] = torch.tensor([10.0, -10.0])  # an acceleration far past what the limit gives
    big = model.update(None, torch.zeros(1, 2, 2), 1.0, {"arm": (mu, None)})
    assert_close(big, torch.tensor([[0.5, -0.5]]), EXACT)
    mu[:, 2, 0] = torch.tensor([0.01, 0.0])  # the next step's small ask is answered at once: nothing wound up
    small = model.update(big, torch.zeros(1, 2, 2), 1.0, {"arm": (mu, None)})
    assert_close(small, torch.tensor([[0.01 * INERTIA[0] / GEAR[0], 0.0]]), {"rtol": 1e-6, "atol": 1e-7})


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"inertia": [0.0, 1.0]}, "inertia must be > 0"),
        ({"damping": -1.0}, "damping must be >= 0"),
        ({"gear": math.nan}, "gear must be > 0"),
        ({"precision": [1.0, 0.0]}, "precision"),
        ({"limits": -1.0}, "limits must be > 0"),
    ],
)
def test_bad_constants_name_the_field(kwargs, message):
    base = {"dt": DT, "precision": [1.0, 1.0]}
    with pytest.raises(ValueError, match=message):
        TorqueActionMap("arm", "proprio", 2, **(base | kwargs))


def test_the_command_needs_angle_and_velocity_gradients_and_three_orders():
    model = _map()
    with pytest.raises(ValueError, match=r"\(B, 2, 2\)"):
        model.update(None, torch.zeros(1, 1, 2), 1.0, {"arm": (torch.zeros(1, 3, 1, 2), None)})
    with pytest.raises(ValueError, match="needs 3 orders"):
        model.update(None, torch.zeros(1, 2, 2), 1.0, {"arm": (torch.zeros(1, 2, 1, 2), None)})


def test_torque_arm_rejects_bad_constants():
    with pytest.raises(ValueError, match="inertia must be > 0"):
        TorqueArm([1.0], [0.0], inertia=0.0)
