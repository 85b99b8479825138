"""The IE arm's Euler substeps chosen from the energy's curvature (``docs/scaling.md``), in float64.

Oracle: the curvature against a Hessian by central finite differences of autograd's gradient
(``FINITE_DIFFERENCE``), scaled by the rates as ``R H`` and its eigenvalues taken without symmetrising by ``R^½``.
"""

from __future__ import annotations

import math

import pytest
import torch

from pcaif.bodies import IEArmSettings, build_ie_arm, curvature_substeps
from pcaif.bodies.ie_arm import STABLE_STEP, BodySettings, VisionSettings
from pcaif.config import ConfigError, IntegratorSettings
from pcaif.core.unit import flatten_beliefs
from pcaif.runner import build_job, resolve_config
from pcaif.tasks import get_task
from tests.common import FINITE_DIFFERENCE

pytestmark = pytest.mark.usefixtures("float64_default")

FD_STEP = 1e-5  #: central differences: truncation O(h²) ≈ 1e-10 times the third derivative


def arm(**kw) -> IEArmSettings:
    """A 3-link arm with a 3:1 ratio of lengths (plant units), a ball to reach and a square to avoid."""
    body = BodySettings(lengths=[150.0, 50.0, 100.0], init_deg=[60.0, 30.0, -20.0])
    scene = {"targets": [{"name": "ball", "start": [120.0, 140.0]}], "obstacles": [{"name": "sq", "start": [60.0, 200.0]}]}
    return IEArmSettings(body=body, **scene, **kw)


def rate_scaled_hessian(agent, obs) -> torch.Tensor:
    """``R H`` of agent 0 at its beliefs: ``H`` by central differences of autograd's gradient."""
    inputs, _ = agent.sensors.read(obs)
    flat, structure = flatten_beliefs(agent.beliefs())
    sizes = [t[0].numel() for t in flat]
    rates = [r for name, has_v in structure for r in ([1.0, agent.units[name].cause_rate] if has_v else [1.0])]

    def gradient(z: torch.Tensor) -> torch.Tensor:
        parts = [p.reshape(t[:1].shape).requires_grad_() for p, t in zip(z.split(sizes), flat, strict=True)]
        beliefs, it = {}, iter(parts)
        for name, has_v in structure:
            beliefs[name] = (next(it), next(it) if has_v else None)
        with torch.enable_grad():
            grads = torch.autograd.grad(agent.free_energy(inputs, beliefs)[0].sum(), parts)
        return torch.cat([g.reshape(-1) for g in grads])

    z = torch.cat([t[0].reshape(-1) for t in flat])
    eye = torch.eye(len(z))
    columns = [(gradient(z + FD_STEP * e) - gradient(z - FD_STEP * e)) / (2 * FD_STEP) for e in eye]
    hessian = torch.stack(columns, dim=1)
    hessian = 0.5 * (hessian + hessian.T)
    rate = torch.cat([torch.full((n,), r) for n, r in zip(sizes, rates, strict=True)])
    return rate[:, None] * hessian


@pytest.mark.parametrize("cause_rate", [1.0, 3.0])
@pytest.mark.parametrize("pi_e", [0.75, 3.0])
def test_curvature_substeps_are_the_fewest_that_keep_every_mode_from_overshooting(pi_e, cause_rate):
    """``K = ⌈dt λ_max(R H) / STABLE_STEP⌉``, ``λ_max`` of the finite-difference Hessian scaled by the rates."""
    settings = arm(vision=VisionSettings(cause_rate=cause_rate))
    settings.ie.pi_extrinsic = pi_e
    agent, plant, _ = build_ie_arm(settings, IntegratorSettings(substeps=1))
    obs, dt = plant.reset(0), 0.3
    lam = torch.linalg.eigvals(rate_scaled_hessian(agent, obs)).real.max().item()
    expected = dt * lam / STABLE_STEP
    assert abs(expected - round(expected)) > 1e-3, "the oracle cannot tell K from K ± 1 here"
    substeps = curvature_substeps(agent, obs, dt)
    assert substeps == math.ceil(expected), (substeps, expected)
    assert dt / substeps * lam <= STABLE_STEP * (1 + FINITE_DIFFERENCE["rtol"])


def test_substeps_zero_are_chosen_at_build_and_the_implicit_step_takes_one():
    settings = arm()
    agent, plant, _ = build_ie_arm(settings, IntegratorSettings(substeps=0))
    assert agent.substeps == curvature_substeps(agent, plant.reset(0), 0.3) > 1
    implicit, _, _ = build_ie_arm(arm(), IntegratorSettings(substeps=0, method="implicit"))
    assert implicit.substeps == 1
    given, _, _ = build_ie_arm(arm(), IntegratorSettings(substeps=5))
    assert given.substeps == 5


def test_a_task_records_the_substeps_it_took_and_the_runner_runs_them():
    job = get_task("deep_reach")(resolve_config("deep_reach"))
    assert job.cfg.integrator.substeps == 0  # the IE arms' default: chosen
    agent, _ = build_job(job)
    assert job.cfg.integrator.substeps == agent.substeps >= 1


def test_the_runner_records_the_substeps_any_build_chose():
    """A build that resolves ``substeps`` 0 without writing the number back (``reacher``'s, which calls
    :func:`~pcaif.bodies.build_ie_arm` itself): :func:`~pcaif.runner.build_job` records the number taken."""
    job = get_task("deep_reach")(resolve_config("deep_reach"))
    settings = job.arm_config()
    job.build = lambda: build_ie_arm(settings, settings.integrator)[:2]
    assert job.cfg.integrator.substeps == 0
    agent, _ = build_job(job)
    assert agent.substeps > 1 and job.cfg.integrator.substeps == agent.substeps


def test_substeps_zero_is_refused_where_nothing_chooses_them():
    with pytest.raises(ConfigError, match="integrator.substeps must be an integer >= 1"):
        resolve_config("reach", {"integrator.substeps": 0})
    with pytest.raises(ConfigError, match="substeps must be an integer >= 0"):
        IntegratorSettings(substeps=-1).validate()
