"""The hybrid agents' categorical beliefs in the record and in TensorBoard, with no task callback.

Oracles: what the agent holds, read directly at each step by a probe callback (the levels' ``v``, the causes'
``v``, the discrete agent's ``q(s)``), the next controls' probabilities by a plain loop over the policies, and the
TensorBoard event file read back with tensorboard's ``EventAccumulator`` against the recorded batch means (the
file stores float32: ``FLOAT32``).
"""

from __future__ import annotations

import pytest
import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from pcaif import Precision, Unit
from pcaif.hybrid import CategoricalCause, HybridAgent, HybridLevel, HybridLevels, posture_intentions
from pcaif.logging import TensorBoardLogger
from pcaif.rollout import Callback, Recorder, rollout
from pcaif.runner import build_job, resolve_config
from pcaif.tasks import get_task
from tests.common import EXACT, FLOAT32, assert_close

STEPS = 25  #: two and a half discrete periods of 10 steps


class Probe(Callback):
    """Reads the agent's categorical beliefs directly after every step, by their owners' own accessors."""

    def __init__(self):
        self.rows: dict[str, list[torch.Tensor]] = {}

    def on_step(self, t, out, obs, info, agent):
        seen = {name: agent.levels.probs_of(name) for name in agent.levels.names}
        discrete = agent.interface.agent
        for factor, q in zip(discrete.factors, discrete.qs, strict=True):
            seen[f"discrete/state/{factor}"] = q
        for f, factor in enumerate(discrete.factors):  # p(u) = Σ_π q(π) [π_0 = u], a loop over the policies
            p = torch.zeros(discrete.batch_size, discrete.policies.num_controls[f], dtype=discrete.q_pi.dtype)
            for k in range(discrete.policies.num_policies):
                p[:, int(discrete.policies.actions[k, 0, f])] += discrete.q_pi[:, k]
            seen[f"discrete/control/{factor}"] = p
        for name, value in seen.items():
            self.rows.setdefault(name, []).append(value.detach().clone())


def run_hybrid_task(task: str, tb_dir=None):
    cfg = resolve_config(task, {"seeds": 2, "steps": STEPS})
    agent, plant = build_job(get_task(task)(cfg))
    recorder, probe = Recorder(), Probe()
    callbacks = [recorder, probe] + ([TensorBoardLogger(tb_dir)] if tb_dir is not None else [])
    rollout(agent, plant, STEPS, seed=cfg.seed, callbacks=callbacks, progress=False)
    if tb_dir is not None:
        callbacks[-1].close()
    return recorder.data, {k: torch.stack(v) for k, v in probe.rows.items()}


@pytest.mark.parametrize("task", ["pick_and_place", "tool_use"])
def test_the_record_holds_every_level_and_the_discrete_posterior(task, float64_default):
    data, seen = run_hybrid_task(task)
    recorded = {k[len("categorical/") :]: v for k, v in data.items() if k.startswith("categorical/")}
    assert set(recorded) == set(seen)
    for name, value in seen.items():
        assert recorded[name].shape == (STEPS, 2, value.shape[-1])
        assert_close(recorded[name], value, EXACT, msg=name)
    # the discrete step at step 10 replanned: the controls' probabilities changed there, and not within the period
    control = next(v for k, v in recorded.items() if "/control/" in k)
    assert not torch.equal(control[8], control[9]) and torch.equal(control[9], control[18])


def test_tensorboard_holds_the_categorical_scalars(tmp_path):
    data, _ = run_hybrid_task("pick_and_place", tmp_path / "tb")
    events = EventAccumulator(str(tmp_path / "tb"), size_guidance={"scalars": 0})
    events.Reload()
    tags = set(events.Tags()["scalars"])
    wanted = {f"categorical/reach/{m}" for m in range(3)} | {f"categorical/grip/{m}" for m in range(2)}
    wanted |= {f"categorical/discrete/state/factor0/{s}" for s in range(54)}
    wanted |= {f"categorical/discrete/control/factor0/{u}" for u in range(6)}
    assert wanted <= tags
    for tag in ("categorical/reach/1", "categorical/grip/1", "categorical/discrete/control/factor0/2"):
        name, index = tag[len("categorical/") :].rsplit("/", 1)
        logged = torch.tensor([e.value for e in events.Scalars(tag)], dtype=torch.float64)
        assert [e.step for e in events.Scalars(tag)] == list(range(STEPS))
        assert_close(logged, data[f"categorical/{name}"][:, :, int(index)].mean(1).double(), FLOAT32, msg=tag)


def test_a_categorical_cause_is_recorded_under_its_name(float64_default):
    """A whole-unit hybrid (``HybridUnit``'s cause): ``categorical/goal`` is the cause's ``v``, which the unit holds."""
    from pcaif import Intentions, Likelihood
    from pcaif.hybrid import HybridUnit, with_stay

    intentions = with_stay(Intentions(torch.zeros(2, 1, 1), torch.tensor([[1.0], [-0.5]])))
    proprio = Likelihood(lambda x, v: x, Precision(torch.tensor([[2.0], [0.8]])), linear=True)
    arm = Unit("arm", (1,), orders=2, dynamics=intentions, dynamics_precision=Precision(1.5), likelihoods={"p": proprio},
               cause_shape=(3,), batch_size=2)  # fmt: skip
    cause = CategoricalCause("goal", 3, window=4, batch_size=2)
    agent = HybridAgent([arm], hybrids=[HybridUnit(arm, "goal", posterior_precision=2.3)], causes=[cause], dt=0.1)
    recorder = Recorder()
    recorder.on_start(agent, None, None)
    inputs = {"arm": {"p": torch.tensor([0.2, 0.6]).view(1, 2, 1).expand(2, 2, 1)}}
    seen = []
    for t in range(10):
        out = agent.step(inputs=inputs)
        recorder.on_step(t, out, {}, {}, agent)
        seen.append(cause.probs.clone())
    recorder.on_end()
    assert_close(recorder.data["categorical/goal"], torch.stack(seen), EXACT)
    assert_close(recorder.data["categorical/goal"], recorder.data["mu_v/arm"][:, :, 0], EXACT)
    goal = recorder.data["categorical/goal"]
    assert not torch.equal(goal[2], goal[3]) and torch.equal(goal[3], goal[6])  # compared at the window's end, then held


def test_a_name_shared_by_a_cause_and_a_level_is_refused():
    levels = HybridLevels(
        [HybridLevel("goal", "arm", posture_intentions(torch.zeros(2, 1)), window=2, posterior_precision=1.0)], {"arm": (1,)}
    )
    arm = Unit("arm", (1,), orders=2, dynamics=levels.dynamics("arm"), dynamics_precision=Precision(1.0))
    with pytest.raises(ValueError, match=r"\['goal'\] name both a cause and a level"):
        HybridAgent([arm], causes=[CategoricalCause("goal", 2, window=2)], levels=levels, dt=0.1)
