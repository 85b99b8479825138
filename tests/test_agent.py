"""Agent-level properties: batching, determinism, checkpoints, parameters vs beliefs, devices.

Oracles: a batch of B agents must equal B separate runs (batch elements never interact); the same
seed must give the same run; a run resumed from a checkpoint must equal the uninterrupted one.
"""

from __future__ import annotations

import copy
import io

import pytest
import torch

from pcaif import Precision, Recorder, rollout
from pcaif.runner import default_dtype, resolve_config
from pcaif.tasks import get_task
from tests.common import EXACT, FLOAT32, assert_close

STEPS = 40


def build(task: str, **overrides):
    cfg = resolve_config(task, {"steps": STEPS, **overrides})
    job = get_task(task)(cfg)
    agent, plant = job.build()
    return job, agent, plant


def run(task: str, steps: int = STEPS, seed: int = 0, **overrides):
    _, agent, plant = build(task, **overrides)
    rec = Recorder()
    rollout(agent, plant, steps, seed=seed, callbacks=[rec], progress=False)
    return rec.data


def run_from(task: str, start_angles: torch.Tensor) -> dict:
    """A rollout whose plant starts each batch element at its own joint angles ``(B, J)``."""
    _, agent, plant = build(task, batch_size=start_angles.shape[0])
    plant.reset(0)
    plant.angles = start_angles.clone()
    plant.observe()
    rec = Recorder()
    rollout(agent, plant, STEPS, callbacks=[rec], progress=False, reset=False)
    return rec.data


@pytest.mark.parametrize("task", ["reach", "track"])
def test_batch_equals_separate_runs(task):
    starts = torch.tensor([[0.0], [0.7], [-1.2]])
    batch = run_from(task, starts)
    for b in range(3):
        single = run_from(task, starts[b : b + 1])
        for key in ("mu_x/arm", "action", "free_energy"):
            assert_close(batch[key][:, b], single[key][:, 0], FLOAT32, msg=f"{task} {key} element {b}")
    assert not torch.allclose(batch["mu_x/arm"][:, 0], batch["mu_x/arm"][:, 1])  # the elements differ


def test_batch_equals_separate_runs_with_different_starts():
    """Affordances with jittered objects: element b of a batch equals a batch-1 run from the same start."""
    _, agent, plant = build("affordances", batch_size=3, start_jitter=30.0)
    plant.reset(5)
    starts = plant.objects.position.clone()  # (B, N, 2)
    rec = Recorder()
    rollout(agent, plant, STEPS, seed=5, callbacks=[rec], progress=False)
    for b in range(3):
        _, single_agent, single_plant = build("affordances", batch_size=1)
        single_plant.reset(0)
        single_plant.objects.position = starts[b : b + 1].clone()
        single_plant.observe()
        single = Recorder()
        rollout(single_agent, single_plant, STEPS, callbacks=[single], progress=False, reset=False)
        for key in ("mu_x/arm", "mu_v/arm", "action", "info/ball"):
            assert_close(single.data[key][:, 0], rec.data[key][:, b], FLOAT32, msg=f"{key} element {b}")


@pytest.mark.parametrize("task", ["reach", "affordances"])
def test_same_seed_same_run(task):
    extra = {"proprio.noise_deg": 0.5}
    a = run(task, seed=3, **extra)
    b = run(task, seed=3, **extra)
    c = run(task, seed=4, **extra)
    for key in a:
        assert torch.equal(a[key], b[key]), key
    assert not torch.equal(a["mu_x/arm"], c["mu_x/arm"])


def test_checkpoint_resumes_bit_for_bit():
    """Run 30 steps, checkpoint agent and plant, run 20 more; a restored copy gives the same 20 steps."""
    _, agent, plant = build("affordances", proprio={"noise_deg": 0.5})
    rollout(agent, plant, 30, seed=1, progress=False)
    buffer = io.BytesIO()
    torch.save({"agent": agent.state_dict(), "plant": plant.state_dict()}, buffer)
    rec_a = Recorder()
    rollout(agent, plant, 20, callbacks=[rec_a], progress=False, reset=False)

    _, agent2, plant2 = build("affordances", proprio={"noise_deg": 0.5})
    buffer.seek(0)
    state = torch.load(buffer, weights_only=False)
    agent2.load_state_dict(state["agent"])
    plant2.load_state_dict(state["plant"])
    rec_b = Recorder()
    rollout(agent2, plant2, 20, callbacks=[rec_b], progress=False, reset=False)
    for key in rec_a.data:
        assert torch.equal(rec_a.data[key], rec_b.data[key]), key


def test_parameters_are_learnables_and_beliefs_are_buffers():
    _, agent, _ = build("affordances")
    assert list(agent.parameters()) == []  # every precision and weight is fixed in this task
    arm = agent.units["arm"]
    arm.likelihoods["proprio"].precision = Precision(torch.ones(2, 3), learnable=True)
    params = dict(agent.named_parameters())
    assert list(params) == ["units.arm.likelihoods.proprio.precision.log_value"]
    state = agent.state_dict()
    assert "units.arm.mu_x" in state and "units.arm.mu_v" in state and "action" in state
    assert all(not k.endswith("mu_x") for k in params)


def test_learnable_precision_gets_gradient_from_free_energy():
    _, agent, plant = build("reach")
    arm = agent.units["arm"]
    arm.dynamics_precision = Precision(2.0, learnable=True)
    obs = plant.reset(0)
    inputs, _ = agent.sensors.read(obs)
    free_energy, _ = agent.free_energy(inputs)
    free_energy.sum().backward()
    grad = arm.dynamics_precision.log_value.grad
    assert grad is not None and torch.isfinite(grad) and grad != 0


def test_to_moves_the_whole_agent():
    _, agent, _ = build("affordances")
    moved = copy.deepcopy(agent).to(torch.float64)
    assert all(t.dtype == torch.float64 for t in moved.state_dict().values() if t.is_floating_point())


def test_float64_runs():
    with default_dtype("float64"):
        data = run("reach", steps=5)
    assert data["mu_x/arm"].dtype == torch.float64


def test_gradient_components_add_up_to_the_update():
    """Σ_terms (−∂E/∂μ̃) recorded by GradientRecorder equals (μ̃_new − μ̃)/Δt − Dμ̃ of the next update."""
    from pcaif import shift
    from pcaif.rollout import GradientRecorder

    _, agent, plant = build("affordances")
    grads = GradientRecorder("arm")
    rollout(agent, plant, 5, seed=0, callbacks=[grads], progress=False)
    total = sum(v[-1] for k, v in grads.data.items() if k.startswith("grad/arm/"))
    mu = agent.units["arm"].mu_x.clone()
    inputs, _ = agent.sensors.read(plant.last_observation)
    new = agent.update(inputs).beliefs["arm"][0]
    # float32, and (new − μ)/Δt amplifies the rounding of the update by 1/Δt: 1e-4 rather than FLOAT32
    assert_close(total, (new - mu) / agent.dt - shift(mu), {"rtol": 1e-4, "atol": 1e-4})


@pytest.mark.usefixtures("float64_default")
def test_substeps_equal_that_many_updates_at_a_fraction_of_dt():
    """``substeps = K``: one plant step integrates beliefs and action in K Euler steps of ``dt/K`` and
    ``dt_action/K``; the oracle is K explicit updates of the same agent with those steps."""
    _, agent, plant = build("reach_avoid")
    obs = plant.reset(0)
    inputs, _ = agent.sensors.read(obs)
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
    assert_close(out.action, ref.action, EXACT)
    assert_close(out.free_energy, ref.free_energy, EXACT)
    assert not torch.allclose(out.action, agent.update(inputs, beliefs, action).action)  # one step of dt differs


def test_substeps_from_the_config_and_their_errors():
    from pcaif.config import ConfigError
    from pcaif.runner import record_task

    _, one = record_task("reach", {"steps": 3})
    job, two = record_task("reach", {"steps": 3, "integrator.substeps": 2})
    assert two["mu_x/arm"].shape == one["mu_x/arm"].shape
    assert not torch.allclose(two["mu_x/arm"][-1], one["mu_x/arm"][-1])  # the config reached the agent
    with pytest.raises(ConfigError, match="integrator.substeps must be an integer >= 1"):
        resolve_config("reach", {"integrator.substeps": 0})
    with pytest.raises(ValueError, match="substeps must be an integer >= 1, got 1.5"):
        build("reach")[1].substeps = 1.5
    with pytest.raises(ConfigError, match="substeps: the agent of task 'tmaze' takes no Euler steps"):
        record_task("tmaze", {"steps": 2, "integrator.substeps": 2})


def test_per_agent_scene_checkpoint_loads_into_another_batch_size():
    """``random_reach`` holds one initial cause per agent; its checkpoint restores into an agent built for
    another batch, with the saved initial causes."""
    _, agent, _ = build("random_reach", batch_size=3)
    _, fresh, _ = build("random_reach", batch_size=2)
    buffer = io.BytesIO()
    torch.save(agent.state_dict(), buffer)
    buffer.seek(0)
    fresh.load_state_dict(torch.load(buffer))
    unit, saved = fresh.units["extrinsic"], agent.units["extrinsic"]
    assert torch.equal(unit.init_cause, saved.init_cause) and unit.init_cause.shape[0] == 3
    fresh.reset()
    assert torch.equal(unit.mu_v[:, 0], saved.init_cause)
