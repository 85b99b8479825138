"""Agent-level properties: batching, determinism, checkpoints, parameters vs beliefs, devices, substeps.

On the tiny agents of ``tests/agents.py`` (one joint, a two-unit affordance agent, an IE pair, a planned
IE arm). Oracles: a batch of B agents must equal B separate runs (batch elements never interact); the
same seed must give the same run, another seed another one; a run resumed from a checkpoint must equal
the uninterrupted one; the recorded gradient components must add up to the update; ``substeps = K`` must
equal K explicit updates of ``dt/K``. The config's ``integrator.substeps`` reaching a task's agent is
checked on short runs of the ``reach`` and ``tmaze`` tasks.
"""

from __future__ import annotations

import copy
import io

import pytest
import torch

from pcaif import Precision, Recorder, rollout
from pcaif.runner import default_dtype, resolve_config
from tests.agents import affordance, ie_pair, joint, planned_arm
from tests.common import EXACT, FLOAT32, assert_close

STEPS = 40

#: name → (builder(batch_size, noise_deg), the unit the proprioception feeds)
AGENTS = {
    "reach": (lambda batch_size=1, noise_deg=0.0: joint(batch_size, noise_deg=noise_deg), "arm"),
    "track": (lambda batch_size=1, noise_deg=0.0: joint(batch_size, track=True, noise_deg=noise_deg), "arm"),
    "affordance": (affordance, "arm"),
    "ie_pair": (ie_pair, "intrinsic"),
}


def run(agent, plant, steps: int = STEPS, seed: int = 0, reset: bool = True) -> dict:
    rec = Recorder()
    rollout(agent, plant, steps, seed=seed, callbacks=[rec], progress=False, reset=reset)
    return rec.data


def run_from(name: str, start_angles: torch.Tensor) -> dict:
    """A rollout whose plant starts each batch element at its own joint angles ``(B, J)``."""
    agent, plant = AGENTS[name][0](start_angles.shape[0])
    plant.reset(0)
    plant.angles = start_angles.clone()
    plant.observe()
    return run(agent, plant, reset=False)


@pytest.mark.parametrize("name", ["reach", "track"])
def test_batch_equals_separate_runs(name):
    starts = torch.tensor([[0.0], [0.7], [-1.2]])
    batch = run_from(name, starts)
    for b in range(3):
        single = run_from(name, starts[b : b + 1])
        for key in ("mu_x/arm", "action", "free_energy"):
            assert_close(batch[key][:, b], single[key][:, 0], FLOAT32, msg=f"{name} {key} element {b}")
    assert not torch.allclose(batch["mu_x/arm"][:, 0], batch["mu_x/arm"][:, 1])  # the elements differ


def test_batch_equals_separate_runs_with_different_starts():
    """An IE pair with a jittered ball: element b of a batch equals a batch-1 run from the same start."""
    agent, plant = ie_pair(3, jitter=0.3)
    plant.reset(5)
    starts = plant.objects.position.clone()  # (B, N, 2)
    batch = run(agent, plant, seed=5)
    keys = ("mu_x/intrinsic", "mu_x/extrinsic", "mu_v/extrinsic", "action", "info/ball")
    for b in range(3):
        single_agent, single_plant = ie_pair(1)
        single_plant.reset(0)
        single_plant.objects.position = starts[b : b + 1].clone()
        single_plant.observe()
        single = run(single_agent, single_plant, reset=False)
        for key in keys:
            assert_close(single[key][:, 0], batch[key][:, b], FLOAT32, msg=f"{key} element {b}")
    assert not torch.allclose(batch["mu_v/extrinsic"][:, 0], batch["mu_v/extrinsic"][:, 1])  # the scenes differ


@pytest.mark.parametrize("name", ["reach", "affordance", "ie_pair"])
def test_same_seed_same_run(name):
    build, unit = AGENTS[name]
    a = run(*build(noise_deg=0.5), seed=3)
    b = run(*build(noise_deg=0.5), seed=3)
    c = run(*build(noise_deg=0.5), seed=4)
    for key in a:
        assert torch.equal(a[key], b[key]), key
    assert not torch.equal(a[f"mu_x/{unit}"], c[f"mu_x/{unit}"])


def test_checkpoint_resumes_bit_for_bit():
    """Run 30 steps, checkpoint agent and plant, run 20 more; a restored copy gives the same 20 steps.

    The IE pair with noisy proprioception: the plant's generator and the cause sensor's history are
    part of the checkpoint."""
    agent, plant = ie_pair(noise_deg=0.5)
    rollout(agent, plant, 30, seed=1, progress=False)
    buffer = io.BytesIO()
    torch.save({"agent": agent.state_dict(), "plant": plant.state_dict()}, buffer)
    a = run(agent, plant, 20, reset=False)

    agent2, plant2 = ie_pair(noise_deg=0.5)
    buffer.seek(0)
    state = torch.load(buffer, weights_only=False)
    agent2.load_state_dict(state["agent"])
    plant2.load_state_dict(state["plant"])
    b = run(agent2, plant2, 20, reset=False)
    for key in a:
        assert torch.equal(a[key], b[key]), key


def test_parameters_are_learnables_and_beliefs_are_buffers():
    agent, _ = ie_pair()
    assert list(agent.parameters()) == []  # every precision, length and weight is fixed
    unit = agent.units["intrinsic"]
    unit.likelihoods["proprio"].precision = Precision(torch.ones(2, 3), learnable=True)
    params = dict(agent.named_parameters())
    assert list(params) == ["units.intrinsic.likelihoods.proprio.precision.log_value"]
    state = agent.state_dict()
    assert "units.intrinsic.mu_x" in state and "units.extrinsic.mu_x" in state and "units.extrinsic.mu_v" in state
    assert "action" in state
    assert all(not k.endswith(("mu_x", "mu_v")) for k in params)
    learnable, _ = ie_pair(learnable_length=True)
    assert list(dict(learnable.named_parameters())) == ["units.extrinsic.prior_x.link.ie.log_lengths"]


def test_learnable_precision_gets_gradient_from_free_energy():
    agent, plant = joint()
    arm = agent.units["arm"]
    arm.dynamics_precision = Precision(2.0, learnable=True)
    obs = plant.reset(0)
    inputs, _ = agent.sensors.read(obs)
    free_energy, _ = agent.free_energy(inputs)
    free_energy.sum().backward()
    grad = arm.dynamics_precision.log_value.grad
    assert grad is not None and torch.isfinite(grad) and grad != 0


def test_to_moves_the_whole_agent():
    agent, _ = ie_pair()
    moved = copy.deepcopy(agent).to(torch.float64)
    assert all(t.dtype == torch.float64 for t in moved.state_dict().values() if t.is_floating_point())


def test_float64_runs():
    with default_dtype("float64"):
        data = run(*joint(), steps=5)
    assert data["mu_x/arm"].dtype == torch.float64


@pytest.mark.parametrize(("name", "unit"), [("affordance", "arm"), ("ie_pair", "extrinsic")])
def test_gradient_components_add_up_to_the_update(name, unit):
    """Σ_terms (−∂E/∂μ̃) recorded by GradientRecorder equals (μ̃_new − μ̃)/Δt − Dμ̃ of the next update."""
    from pcaif import shift
    from pcaif.rollout import GradientRecorder

    agent, plant = AGENTS[name][0]()
    grads = GradientRecorder(unit)
    rollout(agent, plant, 5, seed=0, callbacks=[grads], progress=False)
    total = sum(v[-1] for k, v in grads.data.items() if k.startswith(f"grad/{unit}/"))
    mu = agent.units[unit].mu_x.clone()
    inputs, _ = agent.sensors.read(plant.last_observation)
    new = agent.update(inputs).beliefs[unit][0]
    # float32, and (new − μ)/Δt amplifies the rounding of the update by 1/Δt: 1e-4 rather than FLOAT32
    assert_close(total, (new - mu) / agent.dt - shift(mu), {"rtol": 1e-4, "atol": 1e-4})


@pytest.mark.usefixtures("float64_default")
def test_substeps_equal_that_many_updates_at_a_fraction_of_dt():
    """``substeps = K``: one plant step integrates beliefs and action in K Euler steps of ``dt/K`` and
    ``dt_action/K``; the oracle is K explicit updates of the same agent with those steps. On the planned
    IE arm (a posture path, a repulsion, target and obstacle causes), after a few steps."""
    agent, plant = planned_arm()
    rollout(agent, plant, 3, progress=False)
    inputs, _ = agent.sensors.read(plant.last_observation)
    beliefs, action = agent.beliefs(), agent.action
    agent.substeps = 3
    out = agent.update(inputs, beliefs, action)
    agent.substeps = 1
    dt, dt_action = agent.dt, agent.dt_action
    agent.dt, agent.dt_action = dt / 3, dt_action / 3
    b, a = beliefs, action
    for _ in range(3):
        ref = agent.update(inputs, b, a)
        b, a = ref.beliefs, ref.action
    agent.dt, agent.dt_action = dt, dt_action
    for name in out.beliefs:
        assert_close(out.beliefs[name][0], ref.beliefs[name][0], EXACT, msg=name)
        if out.beliefs[name][1] is not None:
            assert_close(out.beliefs[name][1], ref.beliefs[name][1], EXACT, msg=f"{name} causes")
    assert_close(out.action, ref.action, EXACT)
    assert_close(out.free_energy, ref.free_energy, EXACT)
    assert not torch.allclose(out.action, agent.update(inputs, beliefs, action).action)  # one step of dt differs


def test_substeps_from_the_config_and_their_errors():
    """The config's ``integrator.substeps`` reaches a task's agent (``build_job``), and bad values are refused."""
    from pcaif.config import ConfigError
    from pcaif.runner import record_task

    _, one = record_task("reach", {"steps": 3})
    job, two = record_task("reach", {"steps": 3, "integrator.substeps": 2})
    assert two["mu_x/arm"].shape == one["mu_x/arm"].shape
    assert not torch.allclose(two["mu_x/arm"][-1], one["mu_x/arm"][-1])  # the config reached the agent
    with pytest.raises(ConfigError, match="integrator.substeps must be an integer >= 1"):
        resolve_config("reach", {"integrator.substeps": 0})
    with pytest.raises(ValueError, match="substeps must be an integer >= 1, got 1.5"):
        joint()[0].substeps = 1.5
    with pytest.raises(ConfigError, match="substeps: the agent of task 'tmaze' takes no Euler steps"):
        record_task("tmaze", {"steps": 2, "integrator.substeps": 2})


def test_per_agent_scene_checkpoint_loads_into_another_batch_size():
    """An IE pair with one initial cause per agent (one ball start per batch element): its checkpoint
    restores into an agent built for another batch, with the saved initial causes."""
    agent, _ = ie_pair(3, targets={"ball": (-1, [[1.2, 1.5], [0.5, 2.0], [-1.0, 1.8]])})
    fresh, _ = ie_pair(2, targets={"ball": (-1, [[1.0, 1.0], [2.0, 0.5]])})
    buffer = io.BytesIO()
    torch.save(agent.state_dict(), buffer)
    buffer.seek(0)
    fresh.load_state_dict(torch.load(buffer))
    unit, saved = fresh.units["extrinsic"], agent.units["extrinsic"]
    assert torch.equal(unit.init_cause, saved.init_cause) and unit.init_cause.shape[0] == 3
    fresh.reset()
    assert torch.equal(unit.mu_v[:, 0], saved.init_cause)
