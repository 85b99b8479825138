"""Any Gymnasium environment as a plant: a vector env is the batch, numpy stays at this boundary.

``gymnasium`` is imported when a :class:`GymPlant` is built, so this module imports without it
(``pip install pcaif[gym]`` installs it with MuJoCo).
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from ..core.errors import check_tensor
from .base import Observation

if TYPE_CHECKING:
    import gymnasium

__all__ = ["GymPlant", "ObservationMap", "reacher_observation"]

ObservationMap = Callable[[Any], dict[str, np.ndarray]]  #: raw batched observation → ``{key: (B, …) array}``

REACHER_OBS_DIM = 10  #: Reacher-v5: cos q (2), sin q (2), target (2), q̇ (2), fingertip − target (2)


def reacher_observation(obs: np.ndarray) -> dict[str, np.ndarray]:
    """Named keys of Reacher-v5's ``(B, 10)`` observations (``gymnasium/envs/mujoco/reacher_v5.py``).

    Returns ``joint_cos``, ``joint_sin``, ``joint_velocities`` (rad/s; ``qvel``), ``target``,
    ``fingertip`` (the target plus the observed fingertip − target) and ``joint_angles``
    ``atan2(sin, cos)`` wrapped to ``(−π, π]``, each ``(B, 2)``. Joint 0 is unlimited, so its wrapped
    angle jumps at ``±π``: an :class:`~pcaif.core.angles.AngleSensor` on ``joint_cos``/``joint_sin``
    gives a continuous one.

    Raises:
        ValueError: ``obs`` is not ``(B, 10)``.
    """
    obs = np.asarray(obs)
    if obs.ndim != 2 or obs.shape[1] != REACHER_OBS_DIM:
        raise ValueError(f"reacher_observation: expected shape (B, {REACHER_OBS_DIM}), got {obs.shape}")
    cos, sin, target = obs[:, 0:2], obs[:, 2:4], obs[:, 4:6]
    angles = np.arctan2(sin, cos)
    return {
        "joint_angles": np.where(angles <= -np.pi, angles + 2 * np.pi, angles),
        "joint_cos": cos,
        "joint_sin": sin,
        "joint_velocities": obs[:, 6:8],
        "target": target,
        "fingertip": obs[:, 8:10] + target,
    }


def _default_observation(obs: Any) -> dict[str, np.ndarray]:
    """A ``Dict`` space's observations keep their keys; any other is ``"observation"``."""
    return dict(obs) if isinstance(obs, dict) else {"observation": obs}


class GymPlant:
    """A Gymnasium vector environment as a batched :class:`~pcaif.plants.base.Plant`: env ``i`` is batch row ``i``.

    ``reset(seed)`` resets env ``i`` with seed ``seed + i``, so each row's episodes are reproducible;
    ``reset(None)`` continues every env's own generator. ``step(action)`` clips the ``(B, *A)`` action to a
    ``Box`` action space's bounds (a ``Discrete`` action ``(B,)`` or ``(B, 1)`` is rounded and clipped to
    its range; ``None`` is the zero action, clipped), steps every env, and returns the mapped
    observations and ``info``: ``reward``, ``return`` (the episode's return up to and with this step),
    ``terminated``, ``truncated`` (bool), every numeric entry of the envs' info (e.g. Reacher's
    ``reward_dist``), and ``final_<key>`` for each observation key: the last observation of an episode
    that ended at this step, else the current observation.

    Episodes end through Gymnasium's autoreset. An env built from an id uses ``AutoresetMode.SAME_STEP``:
    on the step an episode ends, ``terminated``/``truncated`` are set, the observation is the first of the
    next episode and ``final_<key>`` the last of the ended one. A given vector env may also use
    ``NEXT_STEP``: then the step after an episode's end resets that env (its action is ignored, its
    reward 0). ``DISABLED`` is refused.

    Bookkeeping (since the last reset): ``rewards``, ``returns`` (of the episodes in progress),
    ``terminated``, ``truncated`` ``(B,)``; ``episode_returns_by_env[i]``, the returns of env ``i``'s
    finished episodes; ``episode_returns``, one ``(B,)`` tensor per episode that every env has finished.

    Checkpoints: a simulator's state cannot be read back in general, so :meth:`state_dict` holds the seed
    of the last seeded reset and every action since (one ``(B, *A)`` row a step), and
    :meth:`load_state_dict` replays them on this plant's envs. That restores the run exactly when the
    env is deterministic given its seeds and actions (MuJoCo's are); a replay that ends on other
    observations than the saved ones raises ``RuntimeError``. The log grows with the run, and a load costs
    as many env steps.

    Args:
        env: a registered id (``"Reacher-v5"``) or a ``gymnasium.vector.VectorEnv``.
        num_envs: the batch size ``B`` (default 1; for a given env, its ``num_envs``).
        seed: the seed of the first reset, done on construction (``None``: unseeded, and then
            :meth:`load_state_dict` cannot replay the run until a seeded reset).
        observation: maps the raw batched observation to ``{key: (B, …) array}`` (e.g.
            :func:`reacher_observation`); default ``{"observation": obs}`` (a ``Dict`` space keeps its keys).
        env_kwargs: keyword arguments of the environment (``gymnasium.make_vec(env, **env_kwargs)``).
        vectorization_mode: ``"sync"``, ``"async"`` or ``"vector_entry_point"`` (the last keeps the entry
            point's autoreset mode).
        device, dtype: of the tensors returned (floats; default dtype ``torch.get_default_dtype()``).

    Raises:
        ValueError: ``num_envs`` differs from a given env's, an unsupported action space or autoreset
            mode, or (from :meth:`step`) an action that is not a finite ``(B, *A)`` tensor.
    """

    def __init__(
        self,
        env: str | gymnasium.vector.VectorEnv,
        num_envs: int | None = None,
        *,
        seed: int = 0,
        observation: ObservationMap | None = None,
        env_kwargs: dict[str, Any] | None = None,
        vectorization_mode: str = "sync",
        device: torch.device | str | None = None,
        dtype: torch.dtype | None = None,
    ):
        import gymnasium

        if isinstance(env, str):
            env = _make_vector_env(env, 1 if num_envs is None else num_envs, env_kwargs or {}, vectorization_mode)
        elif num_envs is not None and num_envs != env.num_envs:
            raise ValueError(f"GymPlant: num_envs={num_envs} but the given vector env has {env.num_envs}")
        self.env = env
        mode = env.metadata.get("autoreset_mode", gymnasium.vector.AutoresetMode.NEXT_STEP)
        if mode not in (gymnasium.vector.AutoresetMode.SAME_STEP, gymnasium.vector.AutoresetMode.NEXT_STEP):
            raise ValueError(f"GymPlant: autoreset mode {mode} is not supported (SAME_STEP or NEXT_STEP)")
        self.batch_size = env.num_envs
        self.observation_map = observation or _default_observation
        self.device = torch.device("cpu") if device is None else torch.device(device)
        self.dtype = dtype or torch.get_default_dtype()
        self._action = _ActionSpace(env.single_action_space, self.batch_size)
        self._seed: int | None = None  # of the last seeded reset; the actions since are in _log, one list a reset
        self._log: list[list[np.ndarray]] = [[]]
        self.reset(seed)

    # ------------------------------------------------------------------ the Plant protocol
    def reset(self, seed: int | None = None) -> Observation:
        """Reset every env (env ``i`` with ``seed + i``; ``None`` continues their generators) and the bookkeeping."""
        seeds = None if seed is None else [seed + i for i in range(self.batch_size)]
        raw, _ = self.env.reset(seed=seeds)
        if seed is not None:
            self._seed, self._log = seed, [[]]
        else:
            self._log.append([])
        zeros = torch.zeros(self.batch_size, dtype=self.dtype, device=self.device)
        self.rewards, self.returns = zeros, zeros.clone()
        self.terminated = self.truncated = torch.zeros(self.batch_size, dtype=torch.bool, device=self.device)
        self.episode_returns_by_env: list[list[float]] = [[] for _ in range(self.batch_size)]
        self.last_observation = self._tensors(self.observation_map(raw), "observation")
        return self.last_observation

    def step(self, action: torch.Tensor | None = None) -> tuple[Observation, Observation]:
        """Apply the ``(B, *A)`` action (clipped to the action space) to every env: ``(observations, info)``."""
        return self._step_numpy(self._action.to_numpy(action))

    def state_dict(self) -> dict:
        """The seed of the last seeded reset, the actions since (one ``(T, B, *A)`` tensor per reset) and the
        last observation (checked after a replay)."""
        segments = [torch.from_numpy(np.stack(seg) if seg else self._action.empty()) for seg in self._log]
        last = {k: v.clone() for k, v in self.last_observation.items()}
        return {"batch_size": self.batch_size, "seed": self._seed, "actions": segments, "last_observation": last}

    def load_state_dict(self, state: dict) -> None:
        """Replay ``state``'s resets and actions on this plant's envs.

        Raises:
            ValueError: the state is of another batch size.
            NotImplementedError: the saved run was never reset with a seed, so it cannot be replayed.
            RuntimeError: the replay ended on other observations than the saved ones (the env is not
                deterministic given its seeds and actions, or is another env).
        """
        if state["batch_size"] != self.batch_size:
            raise ValueError(f"GymPlant: the state is of batch size {state['batch_size']}, this plant's is {self.batch_size}")
        if state["seed"] is None:
            raise NotImplementedError(
                "GymPlant: the saved run was never reset with a seed; a simulator's state cannot be restored"
            )
        self.reset(state["seed"])
        for k, segment in enumerate(state["actions"]):
            if k:
                self.reset(None)
            for action in segment.numpy():
                self._step_numpy(action)
        saved = state["last_observation"]
        now = self.last_observation
        if saved.keys() != now.keys() or any(not torch.equal(now[k], v.to(now[k])) for k, v in saved.items()):
            raise RuntimeError(
                "GymPlant: replaying the saved actions did not reproduce the saved observations (non-deterministic env?)"
            )

    # ------------------------------------------------------------------ bookkeeping
    @property
    def episode_returns(self) -> list[torch.Tensor]:
        """``(B,)`` returns of the ``k``-th finished episode of every env, for each ``k`` every env has finished."""
        done = min(len(r) for r in self.episode_returns_by_env)
        by_env = self.episode_returns_by_env
        return [torch.tensor([r[k] for r in by_env], dtype=self.dtype, device=self.device) for k in range(done)]

    def close(self) -> None:
        """Close the vector env (and its worker processes in ``"async"`` mode)."""
        self.env.close()

    def _step_numpy(self, action: np.ndarray) -> tuple[Observation, Observation]:
        raw, reward, terminated, truncated, infos = self.env.step(action)
        self._log[-1].append(action)
        self.rewards = torch.as_tensor(np.asarray(reward), dtype=self.dtype, device=self.device)
        self.terminated = torch.as_tensor(np.asarray(terminated, dtype=bool), device=self.device)
        self.truncated = torch.as_tensor(np.asarray(truncated, dtype=bool), device=self.device)
        episode_return = self.returns + self.rewards
        done = self.terminated | self.truncated
        for i in done.nonzero().flatten().tolist():
            self.episode_returns_by_env[i].append(float(episode_return[i]))
        self.returns = torch.where(done, torch.zeros_like(episode_return), episode_return)
        obs = self._tensors(self.observation_map(raw), "observation")
        final = self._tensors(self.observation_map(_final_raw(raw, infos)), "final observation")
        info = self._tensors(_numeric_info(infos, self.batch_size), "info")
        info.update({f"final_{k}": v for k, v in final.items()})
        info.update(reward=self.rewards, terminated=self.terminated, truncated=self.truncated)
        info["return"] = episode_return
        self.last_observation = obs
        return obs, info

    def _tensors(self, arrays: dict[str, np.ndarray], what: str) -> Observation:
        """``{key: (B, …) tensor}``: floats (and ints) in the plant's dtype, bools kept."""
        out = {}
        for key, value in arrays.items():
            value = np.asarray(value)
            if value.ndim == 0 or value.shape[0] != self.batch_size:
                raise ValueError(f"GymPlant: {what} '{key}' has shape {value.shape}, not (B={self.batch_size}, ...)")
            dtype = torch.bool if value.dtype == np.bool_ else self.dtype
            out[key] = torch.as_tensor(value, device=self.device).to(dtype)
        return out


class _ActionSpace:
    """The ``(B, *A)`` tensor ↔ numpy conversion of a ``Box`` or ``Discrete`` action space, clipping included."""

    def __init__(self, space, batch: int):
        from gymnasium import spaces

        self.batch = batch
        if isinstance(space, spaces.Box):
            self.shape, self.dtype = tuple(space.shape), space.dtype
            self.low, self.high = space.low, space.high
        elif isinstance(space, spaces.Discrete):
            self.shape, self.dtype = (), np.int64
            self.low, self.high = int(space.start), int(space.start + space.n - 1)
        else:
            raise ValueError(f"GymPlant: action space {space} is not supported (Box or Discrete)")

    def to_numpy(self, action: torch.Tensor | None) -> np.ndarray:
        if action is None:
            return np.clip(np.zeros((self.batch, *self.shape)), self.low, self.high).astype(self.dtype)
        if not self.shape and action.dim() == 2 and action.shape[1] == 1:
            action = action[:, 0]
        check_tensor("GymPlant action", action, (self.batch, *self.shape))
        value = action.detach().cpu().double().numpy()
        if not self.shape:
            value = np.rint(value)
        return np.clip(value, self.low, self.high).astype(self.dtype)

    def empty(self) -> np.ndarray:
        return np.zeros((0, self.batch, *self.shape), dtype=self.dtype)


def _make_vector_env(env_id: str, num_envs: int, env_kwargs: dict[str, Any], mode: str):
    import gymnasium

    vector_kwargs = {} if mode == "vector_entry_point" else {"autoreset_mode": gymnasium.vector.AutoresetMode.SAME_STEP}
    return gymnasium.make_vec(env_id, num_envs, vectorization_mode=mode, vector_kwargs=vector_kwargs, **env_kwargs)


def _final_raw(raw: Any, infos: dict[str, Any]) -> Any:
    """The raw observations with each env whose episode ended at this step (``SAME_STEP``) at its last one."""
    mask = infos.get("_final_obs")
    if mask is None or not np.any(mask):
        return raw
    final = copy.deepcopy(raw)
    for i in np.flatnonzero(mask):
        _set_row(final, int(i), infos["final_obs"][i])
    return final


def _set_row(batch: Any, i: int, single: Any) -> None:
    if isinstance(batch, dict):
        for key in batch:
            _set_row(batch[key], i, single[key])
    else:
        batch[i] = single


def _numeric_info(infos: dict[str, Any], batch: int) -> dict[str, np.ndarray]:
    """The envs' numeric ``(B, …)`` info entries; an env whose episode just ended gives its final step's."""
    final = infos.get("final_info", {})
    out = {}
    for key in {**infos, **final}:
        value = infos.get(key, final.get(key))
        if (
            key.startswith("_")
            or not isinstance(value, np.ndarray)
            or value.dtype.kind not in "biuf"
            or value.shape[:1] != (batch,)
        ):
            continue
        rows = final.get(f"_{key}")
        if rows is not None and np.any(rows):
            value = value.copy()
            value[rows] = final[key][rows]
        out[key] = value
    return out
