"""The functional (``torch.func``) and compiled updates equal the eager autograd update.

Oracle: the eager path, in float64, where the three paths differ only by rounding.
"""

from __future__ import annotations

import torch

from pcaif import Recorder, rollout
from pcaif.runner import default_dtype, resolve_config
from pcaif.tasks import get_task
from tests.common import assert_close

TOL = {"rtol": 1e-9, "atol": 1e-9}  # float64; op order differs between the paths


def trajectories(task: str, steps: int, mode: str, **overrides):
    with default_dtype("float64"):
        cfg = resolve_config(task, {"batch_size": 2, "dtype": "float64", **overrides})
        agent, plant = get_task(task)(cfg).build()
        if mode == "functional":
            agent._compiled = agent._functional_steps  # the pure function, not compiled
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
        agent, _ = get_task("reach_avoid")(resolve_config("reach_avoid", {"dtype": "float64", "plan_iters": 5})).build()
    assert isinstance(agent.units["intrinsic"].dynamics, PosturePath)
    ie = agent.units["extrinsic"].prior_x.link.ie  # planning on a copy leaves the agent's kinematics in float64
    assert ie.log_lengths.dtype == ie.base.dtype == torch.float64
    eager = trajectories("reach_avoid", 10, "eager", plan_iters=20)
    func = trajectories("reach_avoid", 10, "functional", plan_iters=20)
    for key in ("mu_x/intrinsic", "mu_x/extrinsic", "action", "free_energy"):
        assert_close(func[key], eager[key], TOL, msg=key)


def test_compiled_substeps_are_one_graph_and_follow_changes():
    """``substeps`` Euler steps run inside one compiled call; changing them afterwards takes effect."""
    torch._dynamo.reset()
    for substeps in (3, 2):
        eager = trajectories("track", 8, "eager", substeps=substeps)
        compiled = trajectories("track", 8, "compiled", substeps=substeps)
        for key in ("mu_x/arm", "action", "free_energy"):
            assert_close(compiled[key], eager[key], TOL, msg=f"{key} at {substeps} substeps")
    with default_dtype("float64"):
        cfg = resolve_config("track", {"batch_size": 2, "dtype": "float64", "substeps": 3})
        agent, plant = get_task("track")(cfg).build()
        agent.compile_update()
        rollout(agent, plant, 2, progress=False)
        beliefs = agent.beliefs()
        inputs, _ = agent.sensors.read(plant.observe()[0])
        agent.substeps = 1
        one = agent.update(inputs, beliefs)
        agent._compiled = None
        assert_close(one.beliefs["arm"][0], agent.update(inputs, beliefs).beliefs["arm"][0], TOL, msg="after substeps = 1")
