"""The Reacher-v5 baseline (``models/reacher/baseline.py``): its inverse kinematics against forward kinematics
(closed form, float64), its vector-env episodes against single-env ones, and a smoke run against doing nothing."""

from __future__ import annotations

import numpy as np
import pytest

from models.reacher.baseline import (
    ELBOW_LIMIT,
    IKPDController,
    forward_kinematics,
    reach_radii,
    run_episodes,
    two_link_ik,
)


def _reachable_targets(n: int, rng: np.random.Generator) -> np.ndarray:
    """``(n, 2)`` points uniform in angle and radius inside the annulus of reach."""
    r_min, r_max = reach_radii()
    r, phi = rng.uniform(r_min, r_max, n), rng.uniform(-np.pi, np.pi, n)
    return np.stack([r * np.cos(phi), r * np.sin(phi)], axis=-1)


def test_ik_solutions_reach_the_targets_on_both_elbow_branches():
    targets = _reachable_targets(1000, np.random.default_rng(0))
    q = two_link_ik(targets)  # (B, branch, joint)
    for branch in (0, 1):
        np.testing.assert_allclose(forward_kinematics(q[:, branch]), targets, rtol=0, atol=1e-9)
    assert (q[:, 0, 1] >= 0).all() and (q[:, 1, 1] <= 0).all()
    assert (np.abs(q[..., 1]) <= ELBOW_LIMIT + 1e-12).all()


def test_ik_moves_unreachable_targets_radially_to_the_edge_of_reach():
    r_min, r_max = reach_radii()
    phi = np.array([0.3, -2.0])
    targets = np.stack([np.array([0.5 * r_min, 2 * r_max]) * np.cos(phi), np.array([0.5 * r_min, 2 * r_max]) * np.sin(phi)], -1)
    tips = forward_kinematics(two_link_ik(targets)[:, 0])
    np.testing.assert_allclose(np.linalg.norm(tips, axis=-1), [r_min, r_max], atol=1e-9)
    np.testing.assert_allclose(np.arctan2(tips[:, 1], tips[:, 0]), phi, atol=1e-9)


def test_controller_picks_the_elbow_branch_nearer_the_posture():
    target = np.array([[0.12, 0.05]])
    q_both = two_link_ik(target)[0]  # (branch, joint)
    for branch in (0, 1):
        q = q_both[branch] + 0.05  # near this branch
        obs = np.concatenate([np.cos(q), np.sin(q), target[0], np.zeros(4)])[None]
        np.testing.assert_allclose(IKPDController().joint_targets(obs)[0], q_both[branch])


def test_actions_are_batched_and_within_bounds():
    rng = np.random.default_rng(1)
    q = rng.uniform(-np.pi, np.pi, (64, 2))
    obs = np.concatenate([np.cos(q), np.sin(q), rng.uniform(-0.2, 0.2, (64, 2)), rng.normal(size=(64, 2)), np.zeros((64, 2))], 1)
    c = IKPDController()
    a = c(obs)
    assert a.shape == (64, 2)
    assert (np.abs(a) <= np.asarray(c.max_action)).all()
    np.testing.assert_array_equal(np.concatenate([c(obs[i : i + 1]) for i in range(64)]), a)


def test_vector_env_returns_equal_single_env_episodes():
    gym = pytest.importorskip("gymnasium")
    pytest.importorskip("mujoco")
    seeds, controller = [3, 7], IKPDController()
    batched = run_episodes(controller, seeds)
    env = gym.make("Reacher-v5")
    for seed, expected in zip(seeds, batched["returns"], strict=True):
        obs, _ = env.reset(seed=seed)
        total, truncated, steps = 0.0, False, 0
        while not truncated:
            obs, reward, _, truncated, _ = env.step(controller(obs[None])[0])
            total, steps = total + reward, steps + 1
        assert steps == 50
        assert total == pytest.approx(expected, rel=1e-12, abs=1e-12)
    env.close()


def test_baseline_beats_doing_nothing_on_report_seeds():
    pytest.importorskip("gymnasium")
    pytest.importorskip("mujoco")
    seeds = range(100, 105)
    ours = run_episodes(IKPDController(), seeds)
    idle = run_episodes(lambda obs: np.zeros((len(obs), 2)), seeds)
    assert len(ours["returns"]) == 5
    assert ours["mean_return"] > idle["mean_return"]
    assert ours["mean_final_distance"] < idle["mean_final_distance"]


def test_tuning_search_smoke_run(monkeypatch):
    """``benchmarks/reacher_baseline.py``'s search, one tiny generation: seeded, so two runs agree."""
    pytest.importorskip("gymnasium")
    pytest.importorskip("mujoco")
    import importlib
    from pathlib import Path

    monkeypatch.syspath_prepend(str(Path(__file__).resolve().parent.parent / "benchmarks"))
    bench = importlib.import_module("reacher_baseline")
    found = [bench.tune([0, 1], generations=1, population=3, rng=np.random.default_rng(5)) for _ in range(2)]
    assert found[0].shape == (6,) and (found[0][4:] <= 1.0).all()
    np.testing.assert_array_equal(found[0], found[1])


def test_run_episodes_refuses_to_run_past_the_episode():
    with pytest.raises(ValueError, match="one episode"):
        run_episodes(IKPDController(), [0], steps=51)
