"""A classical baseline for Gymnasium's MuJoCo ``Reacher-v5``: analytic inverse kinematics, then joint-space PD.

The plant (``gymnasium/envs/mujoco/assets/reacher.xml``): two hinges, links of 0.1 m and 0.11 m (base to elbow,
elbow to fingertip), motors of gear 200 with actions in ``[-1, 1]``, joint damping 1 and armature 1 (so the
joint-space inertia is ≈ 1 and nearly diagonal), the elbow limited to ``[-3, 3]`` rad, RK4 at 0.01 s with a
frame skip of 2 (``dt`` = 0.02 s), 50 steps an episode. The target is uniform in the disc of radius 0.2 m. The
reward of a step is ``−‖p_fingertip − p_target‖ − w‖a‖²``, and in gymnasium 1.x ``w`` is 1 (the env's
docstring says 0.1; its constructor's default, which ``Reacher-v5`` uses, is 1): effort is expensive, so the
tuned gains are small and the elbow's action is held well inside its bound.

The observation ``(B, 10)``: ``cos q`` (2), ``sin q`` (2), the target's ``(x, y)`` (2), ``q̇`` (2) and
``p_fingertip − p_target`` (2).

    >>> import numpy as np
    >>> q = two_link_ik(np.array([[0.1, 0.1]]), LENGTHS)           # (1, 2, 2): both elbow branches
    >>> np.allclose(forward_kinematics(q[:, 0], LENGTHS), [[0.1, 0.1]])
    True
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

LENGTHS = (0.1, 0.11)  #: base→elbow and elbow→fingertip (reacher.xml: body1 at x 0.1, fingertip 0.11 further)
ELBOW_LIMIT = 3.0  #: |q₂| ≤ 3 rad (reacher.xml, joint1 range)
EPISODE_STEPS = 50  #: Reacher-v5's max_episode_steps


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """``a`` mapped to ``[−π, π)``."""
    return (a + np.pi) % (2 * np.pi) - np.pi


def forward_kinematics(q: np.ndarray, lengths: Sequence[float] = LENGTHS) -> np.ndarray:
    """Fingertip position ``(…, 2)`` of joint angles ``q`` ``(…, 2)``: ``l₁ e(q₁) + l₂ e(q₁ + q₂)``."""
    l1, l2 = lengths
    a1, a12 = q[..., 0], q[..., 0] + q[..., 1]
    return np.stack([l1 * np.cos(a1) + l2 * np.cos(a12), l1 * np.sin(a1) + l2 * np.sin(a12)], axis=-1)


def reach_radii(lengths: Sequence[float] = LENGTHS, elbow_limit: float = ELBOW_LIMIT) -> tuple[float, float]:
    """``(r_min, r_max)``: the annulus the fingertip can reach; ``r_min`` is set by the elbow limit (``|q₂| ≤ elbow_limit``)."""
    l1, l2 = lengths
    return float(np.sqrt(l1**2 + l2**2 + 2 * l1 * l2 * np.cos(elbow_limit))), l1 + l2


def two_link_ik(targets: np.ndarray, lengths: Sequence[float] = LENGTHS, elbow_limit: float = ELBOW_LIMIT) -> np.ndarray:
    """Joint angles ``(B, 2, 2)`` that put the fingertip on ``targets`` ``(B, 2)``: ``[:, 0]`` the branch with
    ``q₂ ≥ 0``, ``[:, 1]`` its mirror with ``q₂ ≤ 0``. A target outside the annulus of reach (:func:`reach_radii`)
    is moved radially to the nearest reachable point.

    With ``r, φ`` the target's polar coordinates: ``cos q₂ = (r² − l₁² − l₂²) / (2 l₁ l₂)`` and
    ``q₁ = φ − atan2(l₂ sin q₂, l₁ + l₂ cos q₂)``.
    """
    l1, l2 = lengths
    r_min, r_max = reach_radii(lengths, elbow_limit)
    r = np.clip(np.linalg.norm(targets, axis=-1), r_min, r_max)  # (B,)
    phi = np.arctan2(targets[:, 1], targets[:, 0])  # (B,)
    q2 = np.arccos(np.clip((r**2 - l1**2 - l2**2) / (2 * l1 * l2), -1.0, 1.0))[:, None] * np.array([1.0, -1.0])  # (B, 2)
    q1 = phi[:, None] - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))  # (B, 2)
    return np.stack([q1, q2], axis=-1)  # (B, branch, joint)


@dataclasses.dataclass(frozen=True)
class IKPDController:
    """Reacher-v5 policy on a batch: IK of the target, then ``a = clip(k_p ⊙ e − k_d ⊙ q̇, −a_max, a_max)``.

    ``e`` is the joint error to the IK solution nearer to the current posture (the shoulder's error wrapped to
    ``[−π, π)``: it turns the short way round). ``kp``, ``kd`` and ``max_action`` are per joint (shoulder, elbow),
    in action units per rad, per rad/s and action units; arrays ``(B, 2)`` give each batch row its own (a batched
    search). The plant's viscous damping (1 N·m·s/rad, i.e. 0.005 action units per rad/s at gear 200) is part of
    what ``kd`` is tuned against. The defaults are the constants tuned on seeds 0–9 by
    ``benchmarks/reacher_baseline.py --tune``: ω_n ≈ 7.7 and 8.2 rad/s, ζ ≈ 0.75 and 0.79 with the plant's damping,
    and the elbow's action held within ±0.315, since the control cost ``‖a‖²`` outweighs the time a larger torque
    would save.

    Args (call): ``obs`` ``(B, 10)``. Returns: actions ``(B, 2)``.
    """

    lengths: tuple[float, float] = LENGTHS
    kp: tuple[float, float] = (0.297, 0.339)
    kd: tuple[float, float] = (0.0531, 0.0597)
    max_action: tuple[float, float] = (0.909, 0.315)
    elbow_limit: float = ELBOW_LIMIT

    def joint_targets(self, obs: np.ndarray) -> np.ndarray:
        """IK branch ``(B, 2)`` nearer (Euclidean, shoulder wrapped) to the current posture ``atan2(sin q, cos q)``."""
        q = np.arctan2(obs[:, 2:4], obs[:, 0:2])  # (B, 2)
        both = two_link_ik(obs[:, 4:6], self.lengths, self.elbow_limit)  # (B, 2, 2)
        err = self._error(both, q[:, None])  # (B, 2, 2)
        nearer = np.argmin((err**2).sum(-1), axis=1)  # (B,)
        return both[np.arange(len(obs)), nearer]

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        q = np.arctan2(obs[:, 2:4], obs[:, 0:2])  # (B, 2)
        e = self._error(self.joint_targets(obs), q)  # (B, 2)
        a = np.asarray(self.kp) * e - np.asarray(self.kd) * obs[:, 6:8]
        limit = np.asarray(self.max_action)
        return np.clip(a, -limit, limit)

    @staticmethod
    def _error(q_target: np.ndarray, q: np.ndarray) -> np.ndarray:
        e = q_target - q
        return np.concatenate([wrap_angle(e[..., :1]), e[..., 1:]], axis=-1)


def run_episodes(controller: Callable[[np.ndarray], np.ndarray], seeds: Sequence[int], steps: int = EPISODE_STEPS) -> dict:
    """One ``Reacher-v5`` episode per seed, all at once in a synchronous vector env, ``controller`` acting on
    the ``(B, 10)`` observations.

    Exactly ``steps`` steps follow the reset (the episode's length: the last one truncates, and gymnasium's
    next-step autoreset would only reset on the step after it, which is never taken).

    Returns: ``{"mean_return", "returns" (one a seed), "mean_final_distance"}``, the final distance being
    ``‖p_fingertip − p_target‖`` after the last step.

    Raises: ``ValueError`` if ``steps`` exceeds the episode (a longer run would mix in autoreset episodes).
    """
    import gymnasium as gym

    if not 1 <= steps <= EPISODE_STEPS:
        raise ValueError(f"steps must be in [1, {EPISODE_STEPS}] (one episode), got {steps}")

    envs = gym.make_vec("Reacher-v5", num_envs=len(seeds), vectorization_mode="sync")
    try:
        obs, _ = envs.reset(seed=list(seeds))
        returns = np.zeros(len(seeds))
        for _ in range(steps):
            obs, reward, _, _, _ = envs.step(controller(obs))
            returns += reward
    finally:
        envs.close()
    final = np.linalg.norm(obs[:, 8:10], axis=-1)
    return {"mean_return": float(returns.mean()), "returns": returns.tolist(), "mean_final_distance": float(final.mean())}
