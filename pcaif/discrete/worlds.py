"""Matrices of classic discrete worlds: the T-maze and a grid world, as tensors for models and processes."""

from __future__ import annotations

import dataclasses

import torch

__all__ = ["WorldSpec", "tmaze", "grid_world", "TMAZE_LOCATIONS", "GRID_ACTIONS"]

#: T-maze locations, also its actions ("go to"): the start, the two arms, the cue
TMAZE_LOCATIONS = ("center", "left", "right", "cue")
#: grid-world moves: (row, column) offsets
GRID_ACTIONS = {"up": (-1, 0), "down": (1, 0), "left": (0, -1), "right": (0, 1), "stay": (0, 0)}


@dataclasses.dataclass
class WorldSpec:
    """``A, B, C, D`` of a world (shared tensors, no batch dimension) and the names of its axes."""

    A: list[torch.Tensor]
    B: list[torch.Tensor]
    C: list[torch.Tensor]
    D: list[torch.Tensor]
    factors: list[str]
    modalities: list[str]


def _tmaze_likelihoods(reward_probability: float, cue_validity: float, dtype) -> list[torch.Tensor]:
    """``A`` over (location 4, context 2): location (4), reward (none, reward, loss), cue (left, right)."""
    loc = torch.eye(4, dtype=dtype).unsqueeze(-1).expand(4, 4, 2).clone()
    reward = torch.zeros(3, 4, 2, dtype=dtype)
    reward[0, 0] = reward[0, 3] = 1.0  # nothing at the center and at the cue
    p, q = reward_probability, 1.0 - reward_probability
    for arm, rewarded in ((1, 0), (2, 1)):  # left arm pays in context 0, right arm in context 1
        reward[1, arm] = torch.tensor([p if c == rewarded else q for c in range(2)], dtype=dtype)
        reward[2, arm] = 1.0 - reward[1, arm]
    cue = torch.full((2, 4, 2), 0.5, dtype=dtype)
    cue[:, 3] = torch.tensor([[cue_validity, 1 - cue_validity], [1 - cue_validity, cue_validity]], dtype=dtype)
    return [loc, reward, cue]


def _tmaze_transitions(dtype) -> list[torch.Tensor]:
    """Location: action ``u`` moves to location ``u`` from the center or the cue; the arms are absorbing."""
    loc = torch.zeros(4, 4, 4, dtype=dtype)
    for u in range(4):
        for s in range(4):
            loc[s if s in (1, 2) else u, s, u] = 1.0
    context = torch.eye(2, dtype=dtype).unsqueeze(-1)  # uncontrolled, constant within a trial
    return [loc, context]


def tmaze(
    reward_probability: float = 0.98,
    cue_validity: float = 1.0,
    reward_preference: float = 3.0,
    context_left_probability: float = 0.5,
    dtype: torch.dtype | None = None,
) -> WorldSpec:
    """The T-maze (Friston et al. 2015; pymdp's tutorial): find which arm pays, from a cue.

    Factors: location (center, left, right, cue; controlled, "go to" actions, arms absorbing) and context
    (reward left / right; fixed within a trial). Modalities: location (exact), reward (none, reward,
    loss: the rewarded arm pays with ``reward_probability``) and cue (left/right: at the cue location it
    shows the context with ``cue_validity``, elsewhere it is uninformative). ``C``: ``±reward_preference``
    nats on reward/loss. ``D``: the center, the context left with ``context_left_probability``.
    """
    dtype = dtype or torch.get_default_dtype()
    C = [
        torch.zeros(4, dtype=dtype),
        torch.tensor([0.0, reward_preference, -reward_preference], dtype=dtype),
        torch.zeros(2, dtype=dtype),
    ]
    D = [
        torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=dtype),
        torch.tensor([context_left_probability, 1 - context_left_probability], dtype=dtype),
    ]
    A = _tmaze_likelihoods(reward_probability, cue_validity, dtype)
    return WorldSpec(A, _tmaze_transitions(dtype), C, D, ["location", "context"], ["location", "reward", "cue"])


def grid_world(
    rows: int,
    cols: int,
    goal: tuple[int, int],
    start: tuple[int, int] = (0, 0),
    preference_scale: float = 1.0,
    dtype: torch.dtype | None = None,
) -> WorldSpec:
    """A ``rows × cols`` grid: one factor (the cell, row-major), five moves (walls stop), the cell observed.

    ``C`` prefers cells near ``goal``: ``C[o] = −preference_scale · manhattan(o, goal)`` (shaped so that a
    short horizon still sees the way). ``D``: the ``start`` cell.
    """
    dtype = dtype or torch.get_default_dtype()
    n = rows * cols
    B = torch.zeros(n, n, len(GRID_ACTIONS), dtype=dtype)
    for s in range(n):
        r, c = divmod(s, cols)
        for u, (dr, dc) in enumerate(GRID_ACTIONS.values()):
            rr, cc = min(max(r + dr, 0), rows - 1), min(max(c + dc, 0), cols - 1)
            B[rr * cols + cc, s, u] = 1.0
    cells = torch.arange(n)
    dist = (cells // cols - goal[0]).abs() + (cells % cols - goal[1]).abs()
    D = torch.zeros(n, dtype=dtype)
    D[start[0] * cols + start[1]] = 1.0
    return WorldSpec([torch.eye(n, dtype=dtype)], [B], [-preference_scale * dist.to(dtype)], [D], ["cell"], ["cell"])
