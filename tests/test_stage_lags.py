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


def test_motion_ratio_is_the_least_squares_factor_of_a_scaled_motion(monkeypatch):
    """A belief whose first order is ``c ẋ + w`` with ``w`` orthogonal to ``ẋ`` at every step (``ẋ`` turned by 90°,
    times a factor) holds the share ``c`` of the motion (``c`` = 1, 0.8, 0.35 in three scenes; float64, 1e-9)."""
    monkeypatch.syspath_prepend(str(BENCHMARKS))
    motion_ratio = importlib.import_module("hybrid_seeds").motion_ratio
    gen = torch.Generator().manual_seed(0)
    real = torch.randn(300, 3, 4, 2, generator=gen, dtype=torch.float64)  # (T, B, links, 2)
    turned = torch.stack([-real[..., 1], real[..., 0]], dim=-1) * torch.rand(300, 3, 4, 1, generator=gen, dtype=torch.float64)
    shares = torch.tensor([1.0, 0.8, 0.35], dtype=torch.float64)
    believed = shares.view(1, 3, 1, 1) * real + turned
    assert_close(motion_ratio(believed, real), shares, CONVERGED)
