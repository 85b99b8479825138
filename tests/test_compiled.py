"""The traced (``torch.func`` + ``make_fx``) and compiled updates equal the eager autograd update.

Oracle: the eager path, in float64, where the three paths differ only by rounding. "functional" runs the
traced graph op by op (``compile_update(inductor=False)``), "compiled" the inductor-compiled graph.
"""

from __future__ import annotations

import torch

from pcaif import Recorder, rollout
from pcaif.runner import build_job, default_dtype, resolve_config
from pcaif.tasks import get_task
from tests.common import assert_close

TOL = {"rtol": 1e-9, "atol": 1e-9}  # float64; op order differs between the paths


def trajectories(task: str, steps: int, mode: str, **overrides):
    with default_dtype("float64"):
        cfg = resolve_config(task, {"batch_size": 2, "dtype": "float64", **overrides})
        agent, plant = build_job(get_task(task)(cfg))  # with the config's substeps
        if mode == "functional":
            agent.compile_update(inductor=False)  # the pure function, traced but not compiled
        elif mode == "compiled":
            agent.compile_update()
        rec = Recorder()
        rollout(agent, plant, steps, callbacks=[rec], progress=False)
    return rec.data


def test_functional_update_equals_eager():
    eager = trajectories("affordances", 30, "eager")
    func = trajectories("affordances", 30, "functional")
    for key in ("mu_x/arm", "mu_v/arm", "mu_x/touch", "action", "free_energy"):
        assert_close(func[key], eager[key], TOL, msg=key)


def test_compiled_update_equals_eager():
    torch._dynamo.reset()
    eager = trajectories("track", 20, "eager")
    compiled = trajectories("track", 20, "compiled")
    for key in ("mu_x/arm", "mu_v/arm", "action", "free_energy"):
        assert_close(compiled[key], eager[key], TOL, msg=key)


def test_functional_update_with_substeps_equals_eager():
    """An IE arm at 4 substeps: the functional path runs the same substeps as the eager one."""
    eager = trajectories("kinematic_tree", 10, "eager")
    func = trajectories("kinematic_tree", 10, "functional")
    assert get_task("kinematic_tree")(resolve_config("kinematic_tree")).build()[0].substeps == 4
    for key in ("mu_x/intrinsic", "mu_x/extrinsic", "action", "free_energy"):
        assert_close(func[key], eager[key], TOL, msg=key)


def test_functional_update_follows_a_planned_path_as_eager():
    """``reach_avoid``'s intrinsic dynamics follow a planned path (argmin, searchsorted, gather): the
    functional path computes them as the eager one does."""
    from pcaif.hierarchy import PosturePath

    with default_dtype("float64"):
        agent, _ = get_task("reach_avoid")(resolve_config("reach_avoid", {"dtype": "float64", "planner.iters": 5})).build()
    assert isinstance(agent.units["intrinsic"].dynamics, PosturePath)
    ie = agent.units["extrinsic"].prior_x.link.ie  # planning on a copy leaves the agent's kinematics in float64
    assert ie.log_lengths.dtype == ie.base.dtype == torch.float64
    eager = trajectories("reach_avoid", 10, "eager", planner={"iters": 20})
    func = trajectories("reach_avoid", 10, "functional", planner={"iters": 20})
    for key in ("mu_x/intrinsic", "mu_x/extrinsic", "action", "free_energy"):
        assert_close(func[key], eager[key], TOL, msg=key)


def test_compiled_substeps_are_one_graph_and_follow_changes():
    """``substeps`` Euler steps run inside one compiled call; changing them afterwards takes effect."""
    torch._dynamo.reset()
    for substeps in (3, 2):
        eager = trajectories("track", 8, "eager", integrator={"substeps": substeps})
        compiled = trajectories("track", 8, "compiled", integrator={"substeps": substeps})
        for key in ("mu_x/arm", "action", "free_energy"):
            assert_close(compiled[key], eager[key], TOL, msg=f"{key} at {substeps} substeps")
    with default_dtype("float64"):
        cfg = resolve_config("track", {"batch_size": 2, "dtype": "float64", "integrator.substeps": 3})
        agent, plant = build_job(get_task("track")(cfg))
        agent.compile_update()
        rollout(agent, plant, 2, progress=False)
        beliefs = agent.beliefs()
        inputs, _ = agent.sensors.read(plant.observe()[0])
        agent.substeps = 1
        one = agent.update(inputs, beliefs)
        compiled, agent._compiled = agent._compiled, None
        assert_close(one.beliefs["arm"][0], agent.update(inputs, beliefs).beliefs["arm"][0], TOL, msg="after substeps = 1")
    assert [key[-1].substeps for key in compiled.graphs] == [3, 1]  # one graph a substeps value


def test_compiled_update_is_pure_and_follows_parameters():
    """An update changes nothing it was given nor anything the agent holds, two calls return distinct
    tensors, and a parameter changed in place (an optimiser's step) is read by the next call."""
    torch._dynamo.reset()
    with default_dtype("float64"):
        cfg = resolve_config("kinematic_tree", {"batch_size": 2, "dtype": "float64", "obstacles": [], "integrator.substeps": 1})
        agent, plant = build_job(get_task("kinematic_tree")(cfg))
        ie = agent.units["extrinsic"].prior_x.link.ie
        ie.log_lengths = torch.nn.Parameter(ie.log_lengths.detach().clone())  # learnable
        agent.compile_update()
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
    """A new batch size, ``dt`` or a buffer replaced by one of another shape gets its own graph; the
    same structure reuses one."""
    from pcaif.hierarchy import PosturePath

    with default_dtype("float64"):
        cfg = resolve_config("reach_avoid", {"dtype": "float64", "planner.iters": 5, "integrator.substeps": 1})
        agent, plant = build_job(get_task("reach_avoid")(cfg))
        agent.compile_update(inductor=False)
        compiled = agent._compiled
        rollout(agent, plant, 2, progress=False)
        assert len(compiled.graphs) == 1
        path = agent.units["intrinsic"].dynamics
        assert isinstance(path, PosturePath)
        waypoints = path.waypoints
        path.set_path(torch.cat([waypoints, waypoints[:, -1:]], dim=1))  # one more waypoint: another shape
        out = agent.step(plant.observe()[0])
        assert len(compiled.graphs) == 1  # the same key, traced again for the new buffer
        compiled_fe = out.free_energy
        agent.dt = agent.dt / 2
        rollout(agent, plant, 1, progress=False, reset=False)
        assert len(compiled.graphs) == 2
    assert torch.isfinite(compiled_fe).all()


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
            cfg = resolve_config("track", {"dtype": "float64"})
            agent, plant = build_job(get_task("track")(cfg))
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
