"""A categorical generative process (the plant of discrete tasks): states and outcomes sampled from ``A, B, D``."""

from __future__ import annotations

from collections.abc import Sequence

import torch

from ..plants.base import Observation
from .agent import NEW_TRIAL
from .model import DiscreteModel

__all__ = ["CategoricalProcess"]


class CategoricalProcess:
    """``s_1 ~ D``, ``s_{t+1} ~ B_u s_t``, ``o_m ~ A_m s_t``, batched, with its own ``torch.Generator``.

    Observations (each ``(B,)``): one integer outcome per modality under its name, and ``new_trial``
    (bool, true at the first step of a trial). ``info`` holds the outcomes and the true state of every
    factor under its name. With ``trial_length`` the trial restarts (a fresh ``s_1 ~ D``) after that many
    observations, whatever the action; without, one trial runs forever.

    Args:
        process: ``A``, ``B``, ``D`` of the process (a :class:`DiscreteModel` with shared tensors; ``C`` is
            not used).
        modalities: observation keys of the modalities; factors: info keys of the factors.
        batch_size: ``B``. trial_length: observations per trial, or ``None``.
    """

    def __init__(
        self,
        process: DiscreteModel,
        modalities: Sequence[str],
        factors: Sequence[str],
        *,
        batch_size: int = 1,
        trial_length: int | None = None,
    ):
        if len(modalities) != process.num_modalities or len(factors) != process.num_factors:
            raise ValueError(
                f"process: needs {process.num_modalities} modality and {process.num_factors} factor names, "
                f"got {list(modalities)} and {list(factors)}"
            )
        for name in ("A", "B", "D"):
            for i, t in enumerate(getattr(process, name)):
                if t.shape[0] != 1:
                    raise ValueError(
                        f"process: {name}[{i}] has batch size {t.shape[0]}; A, B and D must be shared (no batch dimension)"
                    )
        if trial_length is not None and trial_length < 1:
            raise ValueError(f"process: trial_length must be >= 1, got {trial_length}")
        self.process, self.modalities, self.factors = process, list(modalities), list(factors)
        self.batch_size, self.trial_length = batch_size, trial_length
        self.generator = torch.Generator(device=process.B_0.device)
        self.reset(0)

    def _sample(self, probs: torch.Tensor) -> torch.Tensor:
        """One draw per row of ``probs (B, K)``: ``(B,)`` long."""
        return torch.multinomial(probs, 1, generator=self.generator)[:, 0]

    def _initial_states(self) -> torch.Tensor:
        return torch.stack([self._sample(d.expand(self.batch_size, -1)) for d in self.process.D], -1)  # (B, F)

    def reset(self, seed: int | None = None) -> Observation:
        if seed is not None:
            self.generator.manual_seed(seed)
        self.state = self._initial_states()
        self.trial_step = 0
        return self._observe(new_trial=True)[0]

    def step(self, action: torch.Tensor | None) -> tuple[Observation, Observation]:
        """Apply ``(B, F)`` actions (integers, as any dtype; ``None`` = action 0) and observe."""
        action = self._check_action(action)
        if self.trial_length is not None and self.trial_step == self.trial_length - 1:
            self.state, self.trial_step = self._initial_states(), 0
            return self._observe(new_trial=True)
        cols = [b[0][:, s, u].T for b, s, u in zip(self.process.B, self.state.T, action.T, strict=True)]  # (B, S_f)
        self.state = torch.stack([self._sample(c) for c in cols], -1)
        self.trial_step += 1
        return self._observe(new_trial=False)

    def _check_action(self, action: torch.Tensor | None) -> torch.Tensor:
        F = self.process.num_factors
        if action is None:
            return torch.zeros(self.batch_size, F, dtype=torch.long, device=self.state.device)
        if action.shape != (self.batch_size, F):
            raise ValueError(f"process action: expected shape ({self.batch_size}, {F}), got {tuple(action.shape)}")
        if action.is_floating_point() and (action != action.round()).any():
            raise ValueError("process action: actions must be integers")
        action = action.long()
        for f, u in enumerate(self.process.num_controls):
            if (action[:, f] < 0).any() or (action[:, f] >= u).any():
                raise ValueError(f"process action: factor {f} takes actions in [0, {u}), got {action[:, f].tolist()}")
        return action

    def _observe(self, new_trial: bool) -> tuple[Observation, Observation]:
        index = tuple(self.state.T)
        outcomes = {
            key: self._sample(a[0].permute(*range(1, a.dim() - 1), 0)[index])
            for key, a in zip(self.modalities, self.process.A, strict=True)
        }
        info: Observation = dict(outcomes)
        info.update({key: self.state[:, f] for f, key in enumerate(self.factors)})
        obs: Observation = dict(outcomes)
        obs[NEW_TRIAL] = torch.full((self.batch_size,), new_trial, dtype=torch.bool, device=self.state.device)
        info[NEW_TRIAL] = obs[NEW_TRIAL]
        self.last_observation = obs
        return obs, info

    def state_dict(self) -> dict:
        """The true states, the step within the trial, the generator and the last observation."""
        return {
            "state": self.state.clone(),
            "trial_step": self.trial_step,
            "generator": self.generator.get_state(),
            "last_observation": {k: v.clone() for k, v in self.last_observation.items()},
        }

    def load_state_dict(self, state: dict) -> None:
        self.state = state["state"].clone()
        self.trial_step = state["trial_step"]
        self.generator.set_state(state["generator"])
        self.last_observation = {k: v.clone() for k, v in state["last_observation"].items()}
