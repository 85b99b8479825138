"""The traced (``torch.func`` + ``make_fx``) and compiled updates equal the eager autograd update.

On the tiny agents of ``tests/agents.py``, in float64. Oracle: the eager path, where the paths differ only
by rounding. "functional" runs the traced graph op by op (``compile_update(inductor=False)``), "compiled"
the inductor-compiled graph. The agents cover two units linked top-down with intentions and causes (the
affordance agent), an IE pair linked at two orders (``jvp``) with cause paths and a learnable length, an
IE tree at 4 substeps, a planned posture path (argmin, searchsorted, gather) and a repulsion (the planned
arm), a joint following a cause path (substeps, inference mode) and a joint on a hand-written posture path
(traced again for a new path shape, ``dt`` and batch size); every rollout task's agent as configured (at
batch 2), a lambda likelihood over a captured tensor, 16 substeps; and the fallback to eager, with one
warning, for an update that cannot be traced.

An inductor compilation takes 3–20 s a graph on two cores (more for the first one of a process with an
empty cache), so the "compiled" variants carry the ``slow`` marker; the default tier checks the same
traced graphs op by op.
"""

from __future__ import annotations

import warnings

import pytest
import torch

from pcaif import Recorder, rollout
from pcaif.kinematics import BodySpec, LinkSpec
from pcaif.runner import default_dtype
from tests.agents import affordance, ie_pair, joint, path_joint, planned_arm
from tests.common import assert_close

TOL = {"rtol": 1e-9, "atol": 1e-9}  # float64; op order differs between the paths

#: the traced graph run op by op, and the same graph compiled by inductor (slow)
MODES = ["functional", pytest.param("compiled", marks=pytest.mark.slow)]

#: a trunk with two branches, each tip pulled to its own moving ball
TREE = BodySpec(
    [
        LinkSpec("trunk", -1, 1.0, 90.0),
        LinkSpec("left", 0, 0.8, 30.0),
        LinkSpec("left_tip", 1, 0.5, 10.0),
        LinkSpec("right", 0, 0.8, -30.0),
        LinkSpec("right_tip", 3, 0.5, -10.0),
    ]
)
TREE_TARGETS = {"ball_l": (2, [-0.8, 2.0]), "ball_r": (4, [1.0, 1.9])}


def tree_arm(batch_size=2):
    """The IE tree, stiff (``Π_e`` 3) and integrated in 4 substeps, as the IE tasks' ``stiff_ie`` preset."""
    return ie_pair(batch_size, body=TREE, targets=TREE_TARGETS, substeps=4, pi_extrinsic=3.0)


def trajectories(build, steps: int, mode: str) -> dict:
    """``steps`` of the agent ``build()`` makes in float64, run ``eager``, ``functional`` or ``compiled``."""
    with default_dtype("float64"):
        agent, plant = build()
        if mode == "functional":
            agent.compile_update(inductor=False)  # the pure function, traced but not compiled
        elif mode == "compiled":
            agent.compile_update()
        rec = Recorder()
        rollout(agent, plant, steps, callbacks=[rec], progress=False)
    return rec.data


def test_functional_update_equals_eager():
    eager = trajectories(lambda: affordance(2), 30, "eager")
    func = trajectories(lambda: affordance(2), 30, "functional")
    for key in ("mu_x/arm", "mu_v/arm", "mu_x/touch", "action", "free_energy"):
        assert_close(func[key], eager[key], TOL, msg=key)


@pytest.mark.parametrize("mode", MODES)
def test_compiled_update_equals_eager(mode):
    torch._dynamo.reset()
    eager = trajectories(lambda: joint(2, track=True), 20, "eager")
    compiled = trajectories(lambda: joint(2, track=True), 20, mode)
    for key in ("mu_x/arm", "mu_v/arm", "action", "free_energy"):
        assert_close(compiled[key], eager[key], TOL, msg=key)


def test_functional_update_with_substeps_equals_eager():
    """An IE tree at 4 substeps: the functional path runs the same substeps as the eager one."""
    eager = trajectories(tree_arm, 10, "eager")
    func = trajectories(tree_arm, 10, "functional")
    assert tree_arm()[0].substeps == 4
    for key in ("mu_x/intrinsic", "mu_x/extrinsic", "mu_v/extrinsic", "action", "free_energy"):
        assert_close(func[key], eager[key], TOL, msg=key)


def test_functional_update_follows_a_planned_path_as_eager():
    """The planned arm's intrinsic dynamics follow a planned path (argmin, searchsorted, gather): the
    functional path computes them as the eager one does."""
    from pcaif.hierarchy import PosturePath

    with default_dtype("float64"):
        agent, _ = planned_arm()
    assert isinstance(agent.units["intrinsic"].dynamics, PosturePath)
    ie = agent.units["extrinsic"].prior_x.link.ie  # planning on a copy leaves the agent's kinematics in float64
    assert ie.log_lengths.dtype == ie.base.dtype == torch.float64
    ie = planned_arm()[0].units["extrinsic"].prior_x.link.ie  # and in float32 (the plan is made in float64)
    assert ie.log_lengths.dtype == ie.base.dtype == torch.float32
    eager = trajectories(lambda: planned_arm(2), 10, "eager")
    func = trajectories(lambda: planned_arm(2), 10, "functional")
    for key in ("mu_x/intrinsic", "mu_x/extrinsic", "action", "free_energy"):
        assert_close(func[key], eager[key], TOL, msg=key)


@pytest.mark.parametrize("mode", MODES)
def test_compiled_substeps_are_one_graph_and_follow_changes(mode):
    """``substeps`` Euler steps run inside one compiled call; changing them afterwards takes effect."""
    torch._dynamo.reset()
    for substeps in (3, 2):
        eager = trajectories(lambda k=substeps: joint(2, track=True, substeps=k), 8, "eager")
        compiled = trajectories(lambda k=substeps: joint(2, track=True, substeps=k), 8, mode)
        for key in ("mu_x/arm", "action", "free_energy"):
            assert_close(compiled[key], eager[key], TOL, msg=f"{key} at {substeps} substeps")
    with default_dtype("float64"):
        agent, plant = joint(2, track=True, substeps=3)
        agent.compile_update(inductor=mode == "compiled")
        rollout(agent, plant, 2, progress=False)
        beliefs = agent.beliefs()
        inputs, _ = agent.sensors.read(plant.observe()[0])
        agent.substeps = 1
        one = agent.update(inputs, beliefs)
        compiled, agent._compiled = agent._compiled, None
        assert_close(one.beliefs["arm"][0], agent.update(inputs, beliefs).beliefs["arm"][0], TOL, msg="after substeps = 1")
    assert [key[-1].substeps for key in compiled.graphs] == [3, 1]  # one graph a substeps value


@pytest.mark.parametrize("mode", MODES)
def test_compiled_update_is_pure_and_follows_parameters(mode):
    """An update changes nothing it was given nor anything the agent holds, two calls return distinct
    tensors (inductor plans its buffers), and a parameter changed in place (an optimiser's step) is read
    by the next call. On the IE pair with learnable lengths."""
    torch._dynamo.reset()
    with default_dtype("float64"):
        agent, plant = ie_pair(2, learnable_length=True)
        ie = agent.units["extrinsic"].prior_x.link.ie
        assert isinstance(ie.log_lengths, torch.nn.Parameter)  # learnable
        agent.compile_update(inductor=mode == "compiled")
        rollout(agent, plant, 3, progress=False)
        inputs, _ = agent.sensors.read(plant.observe()[0])
        held = {k: v.clone() for k, v in agent.state_dict().items()}
        given = {u: {k: v.clone() for k, v in d.items()} for u, d in inputs.items()}
        first = agent.update(inputs)
        kept = first.beliefs["extrinsic"][0].clone()
        second = agent.update(inputs)
        for key, value in agent.state_dict().items():
            assert torch.equal(value, held[key]), key
        for unit, values in inputs.items():
            for key, value in values.items():
                assert torch.equal(value, given[unit][key]), f"{unit}/{key}"
        assert torch.equal(first.beliefs["extrinsic"][0], kept)  # the second call did not overwrite the first's
        assert first.beliefs["extrinsic"][0].data_ptr() != second.beliefs["extrinsic"][0].data_ptr()
        assert not first.free_energy.requires_grad

        with torch.no_grad():
            ie.log_lengths += 0.1
        moved = agent.update(inputs)
        compiled, agent._compiled = agent._compiled, None
        eager = agent.update(inputs)
        assert_close(moved.free_energy, eager.free_energy, TOL, msg="after a parameter step")
        assert not torch.allclose(moved.free_energy, first.free_energy)
        assert len(compiled.graphs) == 1


def test_traced_update_traces_again_for_new_shapes_and_settings():
    """A buffer replaced by one of another shape (a path's waypoints), a new ``dt`` or a new batch size
    gets its own graph; the same structure reuses one."""
    with default_dtype("float64"):
        agent, plant = path_joint(1)
        agent.compile_update(inductor=False)
        compiled = agent._compiled
        rollout(agent, plant, 2, progress=False)
        assert len(compiled.graphs) == 1
        path = agent.units["arm"].dynamics
        inputs, _ = agent.sensors.read(plant.last_observation)
        before = agent.update(inputs)
        start = path.waypoints[0, 0]
        path.set_path(torch.stack([start - 0.3 * k for k in range(6)]))  # back, in one more waypoint: another shape
        traced = agent.update(inputs)
        assert len(compiled.graphs) == 1  # the same key, traced again for the new buffer
        agent._compiled = None
        eager = agent.update(inputs)
        agent._compiled = compiled
        assert_close(traced.free_energy, eager.free_energy, TOL, msg="free energy after set_path")
        assert_close(traced.beliefs["arm"][0], eager.beliefs["arm"][0], TOL, msg="beliefs after set_path")
        assert_close(traced.action, eager.action, TOL, msg="action after set_path")
        assert not torch.allclose(traced.free_energy, before.free_energy)  # the new path is followed
        agent.dt = agent.dt / 2
        rollout(agent, plant, 1, progress=False, reset=False)
        assert len(compiled.graphs) == 2
        agent.reset(3)
        out = rollout(agent, path_joint(3)[1], 1, progress=False).last
        assert len(compiled.graphs) == 3
    assert torch.isfinite(out.free_energy).all() and out.free_energy.shape == (3,)


def test_compiled_update_of_a_function_and_its_module():
    """``CompiledUpdate`` compiles any pure update function over the module whose state it reads (here a
    quadratic energy, not an agent): it equals the eager call, reads the module's parameters live, and
    traces again for a new static argument."""
    from torch import nn

    from pcaif.core.compiled import CompiledUpdate
    from pcaif.core.update import StepSizes, UpdateFunction

    class Quadratic(nn.Module):
        def __init__(self):
            super().__init__()
            self.pi = nn.Parameter(torch.tensor([1.0, 2.0], dtype=torch.float64))

        def energy(self, inputs, beliefs):
            error = inputs["u"]["o"] - beliefs["u"][0][:, :1]  # (B, 1, 2)
            term = 0.5 * (self.pi * error**2).sum((1, 2))
            return term, {"u/lik": term}

    module = Quadratic()
    fn = UpdateFunction(module.energy, {})
    compiled = CompiledUpdate(fn, module, inductor=False)
    beliefs = {"u": (torch.randn(3, 2, 2, dtype=torch.float64), None)}
    inputs = {"u": {"o": torch.randn(3, 1, 2, dtype=torch.float64)}}
    for sizes in (StepSizes(0.1, 0.1, 2), StepSizes(0.1, 0.1, 2), StepSizes(0.05, 0.1, 3)):
        with torch.no_grad():
            module.pi += 0.5  # an optimiser's step, in place
        got, eager = compiled(beliefs, inputs, None, sizes), fn(beliefs, inputs, None, sizes)
        assert got.action is None and eager.action is None
        assert_close(got.beliefs["u"][0], eager.beliefs["u"][0], TOL, msg=f"beliefs at {sizes}")
        assert_close(got.terms["u/lik"], eager.terms["u/lik"], TOL, msg=f"terms at {sizes}")
    assert [key[-1] for key in compiled.graphs] == [StepSizes(0.1, 0.1, 2), StepSizes(0.05, 0.1, 3)]


def test_traced_update_under_inference_mode_equals_eager():
    """The trace records its own gradient, so a compiled agent also steps (and traces) under
    ``torch.inference_mode()``, as the eager one does under ``torch.no_grad()``."""
    with default_dtype("float64"):
        outs = {}
        for mode in ("eager", "traced"):
            agent, plant = joint(track=True)
            if mode == "traced":
                agent.compile_update(inductor=False)
            obs = plant.reset(0)
            with torch.no_grad() if mode == "eager" else torch.inference_mode():
                for _ in range(3):
                    out = agent.step(obs)
                    obs, _ = plant.step(out.action)
                agent.dt = agent.dt / 2  # traced again, from tensors made in inference mode
                outs[mode] = agent.step(obs)
    assert_close(outs["traced"].free_energy, outs["eager"].free_energy, TOL)
    assert_close(outs["traced"].action, outs["eager"].action, TOL)


def captured_tensor_joint(batch_size: int = 2):
    """The tracking joint whose target likelihood is a lambda over a tensor it captures (no buffer, no parameter)."""
    agent, plant = joint(batch_size, track=True)
    scale = torch.tensor([[0.9]])
    agent.units["arm"].likelihoods["target"].g = lambda x, v: scale * v[:, 0]
    return agent, plant


@pytest.mark.parametrize("mode", MODES)
def test_compiled_update_of_a_lambda_over_a_captured_tensor_equals_eager(mode):
    """A captured tensor is traced as a constant of the graph (it was a FakeTensor ``AssertionError``)."""
    eager = trajectories(captured_tensor_joint, 8, "eager")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # compiled, not fallen back to eager
        compiled = trajectories(captured_tensor_joint, 8, mode)
    for key in ("mu_x/arm", "mu_v/arm", "action", "free_energy"):
        assert_close(compiled[key], eager[key], TOL, msg=key)


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["functional", "compiled"])
def test_compiled_update_at_16_substeps_equals_eager(mode):
    """The IE pair at 16 substeps: one graph of 16 unrolled substeps (inductor's memory planning recursed
    too deep on such graphs). Slow: the trace alone takes half a minute on a loaded machine, the
    compilation about ten."""
    build = lambda: ie_pair(2, substeps=16)  # noqa: E731
    eager = trajectories(build, 3, "eager")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        compiled = trajectories(build, 3, mode)
    for key in ("mu_x/intrinsic", "mu_x/extrinsic", "action", "free_energy"):
        assert_close(compiled[key], eager[key], TOL, msg=key)


class _Untraceable(torch.nn.Module):
    """A prediction with data-dependent Python control flow: it runs eagerly but cannot be traced."""

    def forward(self, x, v=None):
        return x if bool((x > -10).all()) else -x


def test_compile_falls_back_to_eager_with_one_warning():
    """An update that cannot be traced runs eagerly after exactly one warning naming why; a bad call
    raises its own error and leaves the compiled update on."""
    with default_dtype("float64"):
        eager_agent, eager_plant = joint(2)
        agent, plant = joint(2)
        for a in (eager_agent, agent):
            a.units["arm"].likelihoods["proprio"].g = _Untraceable()
        agent.compile_update(inductor=False)
        with pytest.raises(ValueError, match="action map needs the observation"):
            agent.step(inputs={"arm": {}})  # the trace fails, and so does the eager update: the call was bad
        assert agent._compiled.eager_reason is None
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            compiled = rollout(agent, plant, 5, progress=False).last
        expected = rollout(eager_agent, eager_plant, 5, progress=False).last
    (message,) = [str(w.message) for w in caught]
    assert "cannot be traced" in message and "runs eagerly from now on" in message
    assert "_local_scalar_dense" in message or "data-dependent" in message  # the reason is named
    assert_close(compiled.action, expected.action, TOL)
    assert_close(compiled.free_energy, expected.free_energy, TOL)


#: the rollout tasks whose traced update the default tier checks (each traces in a few seconds); the others are slow
QUICK_TASKS = ["reach", "track", "deep_reach", "dynamic_inference", "depth_estimation", "reacher"]
SLOW_TASKS = [
    "affordances",
    "circular_motion",
    "human_body",
    "keep_orientation",
    "kinematic_tree",
    "linear_motion",
    "pick_and_place",
    "random_reach",
    "reach_avoid",
    "sequence",
    "tool_use",
    "two_agents",
]
TASK_CASES = [
    *[(task, "functional") for task in QUICK_TASKS],
    *[pytest.param(task, "functional", marks=pytest.mark.slow) for task in SLOW_TASKS],
    *[
        pytest.param(task, "compiled", marks=pytest.mark.slow)
        for task in [*QUICK_TASKS, *SLOW_TASKS, "tmaze"]
    ],
]


#: tasks whose update cannot be traced, and why: they run eagerly after one warning
FALLS_BACK = {
    "reacher": "integrator 'implicit' cannot be traced",
    "circular_motion": "integrator 'exponential' cannot be traced",
    "linear_motion": "integrator 'exponential' cannot be traced",
}


def task_trajectories(task: str, mode: str, steps: int = 4) -> tuple[dict, list[str]]:
    """``steps`` of ``task``'s agent at batch 2 in float64 (``reach_avoid`` without its planner, whose plan
    takes minutes), run eager, traced or compiled as ``compile=true`` does, and the warnings raised."""
    from pcaif.progress import showing
    from pcaif.runner import build_job, resolve_config
    from pcaif.tasks import get_task

    overrides = {"batch_size": 2, **({"planner.enabled": False} if task == "reach_avoid" else {})}
    with default_dtype("float64"), showing(False), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cfg = resolve_config(task, overrides)
        agent, plant = build_job(get_task(task)(cfg))
        if mode != "eager":
            agent.compile_update(**({"inductor": False} if mode == "functional" else {}))
        rec = Recorder()
        rollout(agent, plant, steps, seed=cfg.seed, callbacks=[rec], progress=False)
    return rec.data, [str(w.message) for w in caught if "compile_update" in str(w.message)]


@pytest.mark.parametrize("task, mode", TASK_CASES)
def test_every_task_compiles_to_its_eager_update(task, mode):
    """Every rollout task's agent, traced (or compiled), takes the eager steps: beliefs, action, energies;
    only a task that cannot be traced warns, once."""
    if task == "reacher":  # a Gymnasium MuJoCo environment: the gym extra
        pytest.importorskip("gymnasium")
        pytest.importorskip("mujoco")
    torch._dynamo.reset()
    (eager, _), (compiled, warned) = task_trajectories(task, "eager"), task_trajectories(task, mode)
    if task in FALLS_BACK:
        assert len(warned) == 1 and FALLS_BACK[task] in warned[0], warned
    else:
        assert warned == []
    assert compiled.keys() == eager.keys()
    for key, value in eager.items():
        if value.is_floating_point():
            assert_close(compiled[key], value, TOL, msg=key)
