"""The lengths of Gymnasium's Reacher-v5 arm, learned from random-action data by the ``learn_kinematics`` job.

What the arm gives is what a camera and proprioception would: the joint angles (unwrapped from the observed
``cos``/``sin``) and the fingertip's position. The elbow is not observed, so it is inferred through the
kinematic chain. The free energy is the one :mod:`train.learn_kinematics` minimises (``eq:kin_lkh``),

    F = ½ π_p ‖θ − μ_θ‖² + ½ π_v ‖o_tip − μ_e,tip[:2]‖² + ½ π_e Σ_j ‖μ_e⁽ʲ⁾ − T(μ_θ,j, l_j)ᵀ μ_e⁽ʲ⁻¹⁾‖²,

minimised over the beliefs ``μ`` of each minibatch (the lengths fixed), then over the log-lengths by one
Adam step (the beliefs fixed). MuJoCo's own lengths are read only to report the error.

    python -m models.reacher.learned --out reacher.npz   # 1 000 random-action steps, for ``pcaif train``
    pcaif train configs/learn_kinematics.yaml --set data=reacher.npz --set init_lengths=[0.05,0.05]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import torch

from pcaif.core.angles import unwrap_angles
from pcaif.progress import bar
from pcaif.runner import resolve_config
from train.learn_kinematics import build_model, build_optimizer, evaluate, model_units, run_epoch, save_npz

__all__ = [
    "INIT_LENGTHS",
    "TRAINING",
    "collect_random_actions",
    "kinematics_dataset",
    "learn_lengths",
    "reacher_lengths",
    "save_dataset",
]

ACTION_HOLD = 5  #: env steps a random action is held: a smooth random policy that sweeps the joints
INIT_LENGTHS = (0.05, 0.05)  #: the wrong initial guess (m); MuJoCo's are 0.1 and 0.11
#: overrides of ``configs/learn_kinematics.yaml`` for 1 000 samples of a 2-link arm: 200 Adam steps, two
#: inference steps each (the fewest that reach the unobserved elbow: the error climbs one level a step)
TRAINING: dict[str, Any] = {"epochs": 20, "minibatch": 100, "inference_steps": 2}


def collect_random_actions(
    steps: int = 1000, seed: int = 0, num_envs: int = 10, hold: int = ACTION_HOLD
) -> dict[str, torch.Tensor]:
    """Run ``num_envs`` Reacher-v5 envs (a :class:`~pcaif.plants.GymPlant`, env ``i`` seeded ``seed + i``) for
    ``steps`` env steps in all, each action uniform in ``[−1, 1]²`` and held for ``hold`` steps.

    Episodes end every 50 steps and restart (autoreset); an episode's first angles are wrapped to ``(−π, π]``
    and unwrapped from there on. Rows are time-major: row ``t · num_envs + i`` is env ``i`` after step ``t``.
    The fingertip is MuJoCo's, not computed from the angles: it matches their kinematics to ~1e-6 m except at
    the elbow's joint limit, where the simulator reports it up to ~1 cm off (about 9 % of the samples of
    seed 0): the camera's noise.

    Returns:
        ``angles (N, 2)`` (rad, unwrapped), ``fingertip (N, 2)`` (m, world frame, the arm's base at 0) and the
        ``actions (N, 2)`` that led to them, ``N = steps``.

    Raises:
        ValueError: ``steps`` is not a positive multiple of ``num_envs``, or ``hold < 1``.
    """
    from pcaif.plants import GymPlant, reacher_observation

    if num_envs < 1 or steps < 1 or steps % num_envs or hold < 1:
        raise ValueError(
            f"collect_random_actions: steps={steps} must be a positive multiple of num_envs={num_envs}, hold={hold} >= 1"
        )
    generator = torch.Generator().manual_seed(seed)
    plant = GymPlant("Reacher-v5", num_envs, seed=seed, observation=reacher_observation)
    obs, rows = plant.last_observation, []
    try:
        angles = unwrap_angles(obs["joint_cos"], obs["joint_sin"])
        for t in bar(range(steps // num_envs), desc="collecting random actions", unit="step"):
            if t % hold == 0:
                action = 2 * torch.rand(num_envs, 2, generator=generator) - 1  # (B, 2)
            obs, info = plant.step(action)
            restarted = (info["terminated"] | info["truncated"])[:, None]  # obs is a new episode's first
            wrapped = unwrap_angles(obs["joint_cos"], obs["joint_sin"])
            angles = torch.where(restarted, wrapped, unwrap_angles(obs["joint_cos"], obs["joint_sin"], angles))
            rows.append((angles, obs["fingertip"], action))
    finally:
        plant.close()
    return {key: torch.cat([row[k] for row in rows]) for k, key in enumerate(("angles", "fingertip", "actions"))}


def kinematics_dataset(data: Mapping[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
    """The ``learn_kinematics`` dataset of a collection: ``angles (N, 2)`` and ``positions (N, 2, 2)``, the
    elbow NaN (not observed) and the fingertip observed."""
    angles, tip = data["angles"], data["fingertip"]
    positions = torch.full((*angles.shape, 2), float("nan"), dtype=tip.dtype)
    positions[:, -1] = tip
    return angles, positions


def reacher_lengths() -> list[float]:
    """MuJoCo's link lengths of Reacher-v5 (:func:`~pcaif.bodies.body_from_mujoco`, tip ``fingertip``), for reports."""
    import gymnasium

    from pcaif.bodies.mujoco import body_from_mujoco

    env = gymnasium.make("Reacher-v5")
    try:
        return list(body_from_mujoco(env.unwrapped.model, tip="fingertip").spec.lengths)
    finally:
        env.close()


def learn_lengths(
    data: Mapping[str, torch.Tensor],
    init_lengths: Sequence[float] = INIT_LENGTHS,
    *,
    settings: Mapping[str, Any] | None = None,
    true_lengths: Sequence[float] | None = None,
) -> tuple[torch.Tensor, dict[str, Any]]:
    """Learn the two link lengths from a collection (:func:`collect_random_actions`) by the ``learn_kinematics`` job.

    Args:
        data: ``angles (N, 2)`` and ``fingertip (N, 2)``.
        init_lengths: the initial guess (m).
        settings: overrides of the job's config, applied over :data:`TRAINING` (any key of
            :class:`~train.learn_kinematics.LearnKinematicsConfig`, e.g. ``epochs``, ``lr``, ``seed``).
        true_lengths: the lengths to report the error against (default MuJoCo's, :func:`reacher_lengths`).

    Returns:
        The learned lengths ``(2,)`` (m) and a report: ``lengths``, ``init_lengths``, ``true_lengths``,
        ``length_error_rel`` (per link, ``|l − l*| / l*``), ``length_error_rel_max``, ``fit_position_error_rel``
        (RMS fingertip error over the reach), ``free_energy_first``/``_final`` (mean over the first/last epoch),
        ``epochs``, ``samples``, ``wall_s``.
    """
    started = time.perf_counter()
    angles, positions = kinematics_dataset(data)
    observed, positions, scale = model_units(positions)
    cfg = resolve_config("learn_kinematics", {**TRAINING, **(settings or {})})
    cfg = dataclasses.replace(cfg, init_lengths=[v / scale for v in init_lengths])  # model units
    batch = min(cfg.minibatch, angles.shape[0])
    agent, ie = build_model(cfg, angles.shape[1], batch, observed)
    optimizer, generator = build_optimizer(agent, ie, cfg), torch.Generator().manual_seed(cfg.seed)
    epochs = bar(range(cfg.epochs), desc="learning the lengths", unit="epoch")
    free_energy = [run_epoch(agent, ie, optimizer, angles, positions, batch, cfg, generator) for _ in epochs]
    record = evaluate(ie, angles, positions, None, scale, observed)
    lengths = torch.tensor(record["lengths"], dtype=torch.float64)
    truth = torch.tensor(reacher_lengths() if true_lengths is None else list(true_lengths), dtype=torch.float64)
    error = ((lengths - truth).abs() / truth).tolist()
    report = {
        "lengths": record["lengths"],
        "init_lengths": list(init_lengths),
        "true_lengths": truth.tolist(),
        "length_error_rel": error,
        "length_error_rel_max": max(error),
        "fit_position_error_rel": record["fit_position_error_rel"],
        "free_energy_first": free_energy[0],
        "free_energy_final": free_energy[-1],
        "epochs": cfg.epochs,
        "samples": angles.shape[0],
        "wall_s": time.perf_counter() - started,
    }
    return lengths.to(torch.get_default_dtype()), report


def save_dataset(path: str | Path, data: Mapping[str, torch.Tensor]) -> None:
    """Write a collection as a ``learn_kinematics`` ``.npz`` (``angles``, ``positions`` with the elbow NaN)."""
    save_npz(path, *kinematics_dataset(data))


def main(argv: list[str] | None = None) -> int:
    """``python -m models.reacher.learned [--steps N] [--seed S] [--num-envs B] --out FILE.npz``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--num-envs", type=int, default=10)
    parser.add_argument("--out", required=True, help="the .npz to write")
    args = parser.parse_args(argv)
    save_dataset(args.out, collect_random_actions(args.steps, args.seed, args.num_envs))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
