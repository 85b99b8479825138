"""``benchmarks/hybrid_seeds.py``'s lag measure (``best_shift``), against a path delayed by a known number of steps."""

from __future__ import annotations

import importlib
import math
from pathlib import Path

import torch

from tests.common import CONVERGED, assert_close

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def test_a_circle_delayed_by_k_steps_lags_by_k_and_sits_one_chord_behind(monkeypatch):
    """A point on a circle of radius R at ω a step, and the same point k steps late (k = 0, 7, 23 in three scenes): the
    lag is k, and at zero shift the follower is the chord 2 R sin(k ω / 2) behind (closed form, float64, 1e-9)."""
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    best_shift = importlib.import_module("hybrid_seeds").best_shift
    radius, omega, delays = 300.0, 0.01, [0, 7, 23]
    t = torch.arange(800, dtype=torch.float64)
    leader = radius * torch.stack([torch.cos(omega * t), torch.sin(omega * t)], dim=-1)  # (T, 2)
    follower = torch.stack([torch.roll(leader, k, dims=0) for k in delays], dim=1)  # (T, B, 2); the wrapped start unused
    lag, distance = best_shift(leader[:, None].expand_as(follower), follower, window=500)
    assert lag.tolist() == delays
    chords = torch.tensor([2 * radius * math.sin(k * omega / 2) for k in delays], dtype=torch.float64)
    assert_close(distance, chords, CONVERGED)
