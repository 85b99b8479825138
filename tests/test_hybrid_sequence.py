"""The ``sequence`` task: the discrete level follows the order in C, the plant's perturbation and contact
memory, the metrics on hand-made records, and the targets on short seeded runs.

Targets (issue 4): every agent touches the three targets in the order of ``C`` (``success`` = 1), also
with another order, jittered targets and proprioceptive noise, while ``t3`` is moved mid-task.
"""

from __future__ import annotations

import io

import pytest
import torch

from models.sequence import N, SequenceTask, discrete_model, hybrid_arm, sequence_planner, sequence_world
from models.sequence.model import sequence_likelihoods, sequence_preferences, sequence_transitions
from pcaif.discrete import DiscreteModel
from pcaif.hybrid import HybridInterface, HybridLevels
from pcaif.rollout import Recorder, rollout
from pcaif.runner import resolve_config
from tests.common import EXACT, assert_close, run_task


def run(**overrides):
    return run_task("sequence", **overrides)


def planner_for(order: list[int], contact: list[int]) -> tuple[HybridInterface, HybridLevels]:
    cfg = resolve_config("sequence", {"order": order})
    _, levels = hybrid_arm(cfg)
    planner = sequence_planner(discrete_model(cfg), cfg.horizon, cfg.gamma, lambda: torch.tensor([contact[0]]), levels, 1)
    return planner, levels


@pytest.mark.parametrize("order", [[1, 2, 3], [3, 1, 2], [2, 3, 1]])
def test_the_discrete_level_follows_the_order_in_its_preferences(order):
    """A scripted world: a goal is reached (and then touched) two discrete steps after it is chosen. The goals the
    discrete level sets as the ``goal`` level's most probable prior must be the targets in the order of C, then the
    last one is held."""
    contact = [0]
    planner, levels = planner_for(order, contact)
    goals, goal, since = [], 0, 0
    planner.start(levels)
    for _ in range(12):
        chosen = int(levels.log_prior[0, 0].argmax())
        goals.append(chosen)
        since = since + 1 if chosen == goal else 1
        goal = chosen
        contact[0] = goal if since >= 2 else 0
        planner.step(levels)  # no continuous evidence: l = 0
    distinct = [g for i, g in enumerate(goals) if i == 0 or g != goals[i - 1]]
    assert distinct == order
    assert goals[-1] == order[-1]


def stochastic_planner(batch: int = 2):
    """The sequence's discrete level with a stochastic ``A_int`` (0.6 on the goal, the rest spread evenly), float64."""
    cfg = resolve_config("sequence", {"batch_size": batch})
    A = sequence_likelihoods(cfg.touch_noise)
    A[1] = 0.6 * A[1] + 0.4 / N
    C = sequence_preferences(cfg.order, cfg.step_preference, cfg.wrong_preference, cfg.stay_preference)
    start = torch.full((N**3,), 0.2 / (N**3 - 1))
    start[0] = 0.8  # a soft D: the first posterior is not certain either
    model = DiscreteModel(A, [sequence_transitions(cfg.rho)], C, [start], dtype=torch.float64)
    contact = torch.tensor([1, 0])
    _, levels = hybrid_arm(cfg)
    return sequence_planner(model, cfg.horizon, cfg.gamma, lambda: contact, levels, cfg.window), levels, A, contact


def test_a_stochastic_intention_likelihood_counts_the_evidence_once(float64_default):
    """Exact Bayes over ``(s, v)`` with a stochastic ``A_int``: ``p(s, v | l, c) ∝ s_τ(s) A_int[v, s] e^{l_v} A_c[c, s]``.
    The discrete posterior after a period is its ``s``-marginal, the goal level's ``v`` within the period its
    ``v``-marginal under the prior alone, ``∝ (A_int s_τ)_v e^{l_v}``; the next period starts at ``v = A_int s_{τ+1}``
    with ``l = 0``. Counting ``l`` a second time there (``σ(ln A_int s_{τ+1} + l)``, what a listener that sets the
    prior of the window that just ended computed) misses by more than 0.02."""
    planner, levels, A, contact = stochastic_planner()
    planner.start(levels)
    prior = planner.agent.prior[0].clone()  # s_τ (B, 64): the period's prior
    evidence = torch.tensor([[0.5, 2.0, -1.0, 0.3], [1.5, -0.5, 0.0, 2.5]])  # l (B, M) at the period's end
    levels.accumulated = evidence.unsqueeze(1).clone()
    levels.compare(torch.tensor([True]))  # the level's window ends with the period
    A_int, A_c = A[1], A[0]  # (V, S), (C, S)
    joint = prior.unsqueeze(-1) * A_int.T * evidence.exp().unsqueeze(1)  # (B, S, V)
    assert_close(levels.probs_of("goal"), joint.sum(1) / joint.sum((1, 2)).unsqueeze(-1), EXACT)
    planner.step(levels)
    posterior = joint.sum(2) * A_c[contact, :]  # (B, S): the contact seen at the step
    assert_close(planner.agent.qs[0], posterior / posterior.sum(-1, keepdim=True), EXACT)
    following = planner.agent.prior[0] @ A_int.T  # A_int s_{τ+1}
    assert_close(levels.probs_of("goal"), following, EXACT)
    assert (levels.accumulated == 0).all()
    twice = torch.softmax(following.log() + evidence, -1)
    assert (twice - following).abs().max() > 0.02


def test_the_order_lives_in_c_alone():
    """Two orders give the same A, B and D buffers; only C differs, by the values written out by hand."""
    first = discrete_model(resolve_config("sequence", {"order": [1, 2, 3]}))
    second = discrete_model(resolve_config("sequence", {"order": [3, 1, 2]}))
    for name in ("A", "B", "D"):
        for x, y in zip(getattr(first, name), getattr(second, name), strict=True):
            assert torch.equal(x, y), name
    c1, c2 = first.C[2][0], second.C[2][0]  # the progress modality (p, a), index p * N + a
    assert not torch.equal(c1, c2)
    for c, wanted in ((c1, [(0, 1), (1, 2), (2, 3)]), (c2, [(0, 3), (3, 1), (1, 2)])):
        by_hand = torch.full((N * N,), -12.0)
        by_hand[0] = 0.0  # (none, none): the start
        for k, (p, a) in enumerate(wanted):
            by_hand[p * N + a] = 6.0 * (k + 1)
        assert torch.equal(c, by_hand)
    assert torch.equal(first.C[0], second.C[0]) and torch.equal(first.C[1], second.C[1])


def test_plant_moves_the_target_and_remembers_contacts():
    cfg = resolve_config("sequence", {"move_step": 2, "window": 3, "batch_size": 2})
    plant = sequence_world(cfg)
    plant.reset(0)
    for _ in range(3):
        obs, info = plant.step(torch.zeros(2, 4))
    assert torch.allclose(info["t3"], torch.tensor(cfg.moved_to).expand(2, 2))
    plant.plant.angles = torch.zeros(2, 4)  # a hand placed on t1 for one step, then away
    plant.plant.objects.position[:, 0] = torch.tensor([500.0, 0.0])
    obs, _ = plant.step(torch.zeros(2, 4))
    assert obs["contact"][:, 0].tolist() == [1.0, 1.0]
    plant.plant.objects.position[:, 0] = torch.tensor([0.0, 500.0])
    seen = [plant.step(torch.zeros(2, 4))[0]["contact"][0, 0].item() for _ in range(3)]
    assert seen == [1.0, 1.0, 0.0]  # remembered for window = 3 steps


def test_metrics_on_hand_made_records():
    cfg = resolve_config("sequence", {"order": [2, 1, 3], "steps": 6})
    job = SequenceTask(cfg)
    touch = {k: torch.zeros(6, 2, 1) for k in ("t1", "t2", "t3")}
    touch["t2"][1, 0] = 1  # agent 0: t2 at 1, t1 at 3, t3 at 5: the order of C
    touch["t1"][3, 0] = 1
    touch["t3"][5, 0] = 1
    touch["t1"][0, 1] = 1  # agent 1: t1 first, out of order
    touch["t2"][2, 1] = 1
    touch["t3"][4, 1] = 1
    data = {f"info/touch_{k}": v for k, v in touch.items()}
    assert job.first_touches(data).tolist() == [[1, 3, 5], [2, 0, 4]]
    m = job.metrics(data)
    assert m["success"] == 0.5 and m["steps_per_target"] == [1.0, 2.0, 2.0] and m["replans"] is None


def planner_state(job: SequenceTask) -> dict[str, torch.Tensor]:
    planner = job.planner
    return {"states": planner.agent.states, "t": torch.tensor(planner.agent.t), "replans": planner.replans}


def build(cfg):
    job = SequenceTask(cfg)
    return (job, *job.build())


def test_checkpoint_resume_across_window_boundaries_is_exact():
    """Finding 3: the discrete planner is part of the agent's state, so agent + plant state dicts saved mid-window
    (step 25, windows of 10) resume bit for bit: the next 35 steps (three window ends) equal the uninterrupted run."""
    cfg = resolve_config("sequence", {"steps": 60})
    uninterrupted, agent, plant = build(cfg)
    whole = Recorder()
    rollout(agent, plant, 60, seed=cfg.seed, callbacks=[whole], progress=False)
    job, agent, plant = build(cfg)
    first = Recorder()
    rollout(agent, plant, 25, seed=cfg.seed, callbacks=[first], progress=False)
    buffer = io.BytesIO()
    torch.save({"agent": agent.state_dict(), "plant": plant.state_dict()}, buffer)
    buffer.seek(0)
    saved = torch.load(buffer, weights_only=False)
    resumed_job, resumed, plant2 = build(cfg)
    resumed.load_state_dict(saved["agent"])
    plant2.load_state_dict(saved["plant"])
    rest = Recorder()
    rollout(resumed, plant2, 35, seed=None, callbacks=[rest], progress=False, reset=False)
    for key, value in whole.data.items():
        assert torch.equal(torch.cat([first.data[key], rest.data[key]]), value), key
    expected = planner_state(uninterrupted)
    assert int(expected["t"]) == 7  # a discrete step before step 1, then at the ends of steps 10, 20, …, 60
    for key, value in planner_state(resumed_job).items():
        assert torch.equal(value, expected[key]), key


def test_the_planner_moves_and_resets_with_the_agent():
    """Finding 3: ``agent.to()`` reaches the discrete level (buffers and caches), and ``agent.reset()`` restarts it."""
    cfg = resolve_config("sequence", {"steps": 12})
    job, agent, plant = build(cfg)
    agent.to(torch.float64)
    planner = job.planner
    assert planner.agent.model.A_0.dtype == torch.float64 and planner.agent.model._A_flat.dtype == torch.float64
    rollout(agent, plant, 12, seed=0, progress=False)
    assert planner.agent.t == 2 and planner.agent.states.dtype == torch.float64  # before step 1, after step 10
    agent.reset()
    start = torch.zeros(N**3, dtype=torch.float64)
    start[0] = 1.0  # D: nothing reached, goal "stay"
    assert planner.agent.t == 0 and torch.equal(planner.agent.states[0], start)
    assert planner.replans.tolist() == [0] and planner.planned.tolist() == [[-1]]


def test_touches_the_targets_in_order_while_one_is_moved():
    job, data = run(steps=170)  # the last target is reached by step ~140
    m = job.metrics(data)
    assert m["success"] == 1.0
    assert m["first_touch"][2] > job.cfg.move_step  # t3 was reached where it had been moved to


def test_another_order_with_jitter_and_noise():
    job, data = run(order=[3, 1, 2], steps=170, batch_size=4, start_jitter=20.0, proprio={"noise_deg": 1.0}, seed=1)
    assert job.metrics(data)["success"] == 1.0
