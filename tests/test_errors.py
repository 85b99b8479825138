"""Bad input gets a clear error that names the field, raised before any state changes."""

from __future__ import annotations

import math

import pytest
import torch

from pcaif import Agent, ConfigError, DivergenceError, Likelihood, ObjectSpec, Precision, Unit
from pcaif.config import parse_overrides
from pcaif.runner import resolve_config
from pcaif.tasks import get_task

#: the step's checks in eager mode and with the traced update (whose graph reports non-finite values;
#: ``inductor=False`` runs the same graph uncompiled, so these tests need no compilation)
MODES = ["eager", "traced"]


def reach_agent(mode="eager", **overrides):
    cfg = resolve_config("reach", overrides)
    job = get_task("reach")(cfg)
    agent, plant = job.build()
    if mode == "traced":
        agent.compile_update(inductor=False)
    return agent, plant


def snapshot(agent):
    return {k: v.clone() for k, v in agent.state_dict().items()}


def assert_unchanged(agent, before):
    after = agent.state_dict()
    assert before.keys() == after.keys()
    for key, value in before.items():
        assert torch.equal(value, after[key]), key


@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), [1.0, 0.0]])
def test_non_positive_precision(value):
    with pytest.raises(ValueError, match="arm/proprio: precisions must be finite and > 0"):
        Precision(value, name="arm/proprio")


def test_precision_that_does_not_broadcast():
    unit = Unit("arm", (3,), likelihoods={"p": Likelihood(lambda x, v: x, Precision(torch.ones(2), name="arm/p"))})
    agent = Agent([unit], dt=0.1)
    with pytest.raises(ValueError, match=r"arm/p: precision of shape \(2,\) does not broadcast"):
        agent.step(inputs={"arm": {"p": torch.zeros(1, 1, 3)}})


@pytest.mark.parametrize("mode", MODES)
def test_wrong_observation_shape_leaves_agent_unchanged(mode):
    agent, plant = reach_agent(mode)
    obs = plant.reset(0)
    agent.step(obs)
    before = snapshot(agent)
    bad = dict(obs, joint_angles=torch.zeros(1, 2), joint_velocities=torch.zeros(1, 2))
    with pytest.raises(
        ValueError, match=r"modality 'proprio': observation shape \(1, 2, 2\) does not match the prediction \(1, 2, 1\)"
    ):
        agent.step(bad)
    assert_unchanged(agent, before)
    with pytest.raises(ValueError, match=r"sensor 'arm/proprio': its sources must have one shape"):
        agent.step(dict(obs, joint_angles=torch.zeros(1, 2)))
    assert_unchanged(agent, before)


@pytest.mark.parametrize("mode", MODES)
def test_wrong_batch_size_is_named(mode):
    agent, plant = reach_agent(mode)
    obs = plant.reset(0)
    bad = dict(obs, joint_angles=torch.zeros(4, 1), joint_velocities=torch.zeros(4, 1))
    with pytest.raises(ValueError, match=r"unit 'arm', input 'proprio': expected shape \(1, \*, \*\), got \(4, 2, 1\)"):
        agent.step(bad)


@pytest.mark.parametrize("mode", MODES)
def test_nan_observation_leaves_agent_unchanged(mode):
    agent, plant = reach_agent(mode)
    obs = plant.reset(0)
    before = snapshot(agent)
    with pytest.raises(ValueError, match="observation 'joint_angles': contains NaN or Inf"):
        agent.step(dict(obs, joint_angles=torch.full((1, 1), math.nan)))
    assert_unchanged(agent, before)
    with pytest.raises(ValueError, match="unit 'arm', input 'target': contains NaN or Inf"):
        agent.step(obs, inputs={"arm": {"target": torch.full((1, 1, 2), math.inf)}})
    assert_unchanged(agent, before)


@pytest.mark.parametrize("mode", MODES)
def test_non_finite_stored_state_is_named_and_left_unchanged(mode):
    """NaN/Inf set by hand in the stored beliefs or action: one error in both modes, nothing stored."""
    agent, plant = reach_agent(mode)
    obs = plant.reset(0)
    agent.step(obs)
    agent.units["arm"].mu_x[0, 0, 0] = math.nan
    before = snapshot(agent)
    exact = {"rtol": 0, "atol": 0, "equal_nan": True}  # the NaN stays where it was put
    with pytest.raises(DivergenceError, match=r"unit 'arm': the stored beliefs contain NaN/Inf \(set by hand\?\)"):
        agent.step(obs)
    torch.testing.assert_close(agent.state_dict(), before, **exact)
    agent.reset()
    agent.step(obs)
    agent.action[0, 0] = math.inf
    before = snapshot(agent)
    with pytest.raises(DivergenceError, match="the stored action contains NaN/Inf at step 1"):
        agent.step(obs)
    torch.testing.assert_close(agent.state_dict(), before, **exact)


@pytest.mark.parametrize("mode", MODES)
def test_missing_observation(mode):
    agent, plant = reach_agent(mode)
    obs = plant.reset(0)
    del obs["joint_velocities"]
    with pytest.raises(ValueError, match="observation 'joint_velocities' missing"):
        agent.step(obs)


@pytest.mark.parametrize("mode", MODES)
def test_diverging_dt_names_the_unit_and_leaves_agent_unchanged(mode):
    agent, plant = reach_agent(mode, integrator={"dt": 50.0}, proprio={"dt_action": 0.1})
    obs = plant.reset(0)
    with pytest.raises(DivergenceError) as info:
        for _ in range(100):
            before = snapshot(agent)
            out = agent.step(obs)
            obs, _ = plant.step(out.action)
    assert "unit 'arm'" in str(info.value) and "smaller dt" in str(info.value)
    assert_unchanged(agent, before)


def test_unknown_config_key_lists_valid_keys():
    with pytest.raises(ConfigError, match=r"unknown key 'rho'; valid keys: steps, seed, .*rho_deg"):
        resolve_config("reach", {"rho": 1.0})
    # a nested key lists the valid keys of its own group
    with pytest.raises(ConfigError, match=r"unknown key 'planner.iter'; valid keys under 'planner': enabled, .*iters"):
        resolve_config("reach_avoid", {"planner.iter": 5})
    with pytest.raises(ConfigError, match=r"'planner' is a group of settings \(enabled, .*\), got 3"):
        resolve_config("reach_avoid", {"planner": 3})


def test_bad_config_value_type_and_range():
    with pytest.raises(ConfigError, match="rho_deg: Value 'abc' of type 'str' could not be converted to Float"):
        resolve_config("reach", {"rho_deg": "abc"})
    with pytest.raises(ConfigError, match="integrator.dt must be finite and > 0"):
        resolve_config("reach", {"integrator.dt": -1})
    with pytest.raises(ConfigError, match="--set expects key=value"):
        parse_overrides(["dt"])


def test_unknown_task():
    with pytest.raises(KeyError, match=r"unknown task 'nope'; tasks: .*affordances, .*reach, .*track"):
        get_task("nope")


def test_bad_plant_action_and_object():
    _, plant = reach_agent()
    plant.reset(0)
    with pytest.raises(ValueError, match=r"arm action: expected shape \(1, 1\), got \(1, 3\)"):
        plant.step(torch.zeros(1, 3))
    with pytest.raises(ValueError, match="object 'x': motion must be one of"):
        ObjectSpec("x", motion="zigzag")


def test_unit_construction_errors():
    with pytest.raises(ValueError, match="unit .u.: dynamics of order 1 need orders >= 2 and a dynamics_precision, got orders 1"):
        Unit("u", (1,), orders=1, dynamics=lambda x, v: x, dynamics_precision=Precision(1.0))
    with pytest.raises(ValueError, match=r"unit 'u': init_state of shape \(2,\) does not fit \(3,\)"):
        Unit("u", (3,), init_state=torch.zeros(2))
    with pytest.raises(ValueError, match="unit names must be unique"):
        Agent([Unit("u", (1,)), Unit("u", (1,))], dt=0.1)
    # one initial cause per agent: kept per agent, and a reset to another batch size is refused
    unit = Unit(
        "u", (1,), orders=2, cause_shape=(2,), cause_orders=2, init_cause=torch.tensor([[1.0, 2.0], [3.0, 4.0]]), batch_size=2
    )
    assert unit.mu_v[:, 0].tolist() == [[1.0, 2.0], [3.0, 4.0]]
    other = Unit("w", (1,), batch_size=2)
    agent = Agent([other, unit], dt=0.1)
    with pytest.raises(ValueError, match="unit 'u': init_cause holds 2 agents, cannot reset to 3"):
        agent.reset(3)
    assert unit.mu_x.shape[0] == other.mu_x.shape[0] == 2 and unit.mu_v.shape[0] == 2  # nothing changed
    with pytest.raises(ValueError, match=r"unit 'u': init_cause of shape \(3, 2\) does not fit \(2, 2\)"):
        Unit("u", (1,), cause_shape=(2,), init_cause=torch.zeros(3, 2), batch_size=2)


def test_config_list_elements_device_and_links_are_checked():
    with pytest.raises(ConfigError, match=r"lengths\[1\]: Value 'b' of type 'str' could not be converted to Float"):
        resolve_config("affordances", {"lengths": [1.0, "b", 2.0]})
    with pytest.raises(ConfigError, match=r"ball_start must have 2 entries"):
        resolve_config("affordances", {"ball_start": [1.0]})
    with pytest.raises(ConfigError, match="device: 'cdua' is not a torch device"):
        resolve_config("reach", {"device": "cdua"})
    with pytest.raises(ConfigError, match=r"targets\[0\].link: 9 is not a link of this 4-link body"):
        resolve_config("reach_avoid", {"targets": [{"name": "ball", "start": [1.0, 1.0], "link": 9}]})
    with pytest.raises(ConfigError, match="joint_limits.pi must be finite and >= 0"):
        resolve_config("random_reach", {"joint_limits.pi": -1.0})
    with pytest.raises(ConfigError, match="target_box 400.0 is too large for this arm"):
        resolve_config("random_reach", {"mode": "moving", "target_box": 400.0})
    with pytest.raises(ConfigError, match="obstacle_constraint.pi must be finite and >= 0"):
        resolve_config("reach_avoid", {"obstacle_constraint.pi": -1.0})
    with pytest.raises(ConfigError, match="obstacle_constraint.orders must be 1 or 2"):
        resolve_config("reach_avoid", {"obstacle_constraint.orders": 3})
    with pytest.raises(ConfigError, match=r"obstacle_constraint.sources must be some of \['frames', 'angles'\]"):
        resolve_config("reach_avoid", {"obstacle_constraint.sources": ["joints"]})
    two_targets = [{"name": "a", "start": [1.0, 1.0]}, {"name": "b", "start": [2.0, 1.0]}]
    with pytest.raises(ConfigError, match="planner.enabled: plans a path to one target, got 2 targets"):
        resolve_config("reach_avoid", {"targets": two_targets})
    with pytest.raises(ConfigError, match="planner.waypoints must be an integer >= 1, got 0"):
        resolve_config("reach_avoid", {"planner.waypoints": 0})
    with pytest.raises(ConfigError, match="planner.margin must be finite and >= 0"):
        resolve_config("reach_avoid", {"planner.margin": -5.0})
    with pytest.raises(ConfigError, match="planner.speed"):
        resolve_config("reach_avoid", {"planner.speed": 0.0})
    with pytest.raises(ConfigError, match="joint_limits.pi: this agent already has a prior over the angles"):
        get_task("keep_orientation")(resolve_config("keep_orientation", {"joint_limits.pi": 1.0})).build()


def test_missing_proprioception_for_the_action_map():
    agent, plant = reach_agent()
    with pytest.raises(ValueError, match="the action map needs the observation 'arm/proprio'"):
        agent.step(inputs={"arm": {}})
