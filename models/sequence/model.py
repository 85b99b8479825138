"""The discrete level of ``sequence``: states ``(p, a, g)``, ``A``, ``B``, ``C`` over them, its hybrid level and interface."""

from __future__ import annotations

import itertools

import torch

from pcaif import (
    Likelihood,
    Precision,
    Unit,
)
from pcaif.bodies import proprio_pathway
from pcaif.bodies.arm import HandPositions
from pcaif.core import copy_intentions
from pcaif.discrete import DiscreteAgent, DiscreteModel, DiscreteSettings, Policies
from pcaif.hybrid import HybridInterface, HybridLevel, HybridLevels, with_stay

from .config import SequenceConfig

TARGETS = ("t1", "t2", "t3")  #: entities 1–3 of the hidden states; intentions and contacts 1–3 (0: stay / none)

N = 1 + len(TARGETS)

MODALITIES = ("contact", "intention", "progress")


def state_index(p: int, a: int, g: int) -> int:
    """Index of the discrete state ``(p, a, g)`` (previous target reached, last target reached, goal)."""
    return (p * N + a) * N + g


def sequence_transitions(rho: float) -> torch.Tensor:
    """``B[s', s, u]``: ``g ← u``; going to a new target ``u`` reaches it with probability ``rho``."""
    b = torch.zeros(N**3, N**3, N)
    for p, a, g in itertools.product(range(N), repeat=3):
        s = state_index(p, a, g)
        for u in range(N):
            if u in (0, a):  # stay, or keep holding the target reached
                b[state_index(p, a, u), s, u] = 1.0
            else:
                b[state_index(a, u, u), s, u] += rho
                b[state_index(p, a, u), s, u] += 1 - rho
    return b


def sequence_likelihoods(touch_noise: float) -> list[torch.Tensor]:
    """``A`` of the contact, intention and progress modalities, each ``(O, 64)``."""
    contact, intention, progress = torch.zeros(N, N**3), torch.zeros(N, N**3), torch.zeros(N * N, N**3)
    for p, a, g in itertools.product(range(N), repeat=3):
        s = state_index(p, a, g)
        held = a != 0 and g in (0, a)  # the hand stays on the target it reached
        contact[:, s] = touch_noise / N
        contact[a if held else 0, s] += 1 - touch_noise
        intention[g, s] = 1.0
        progress[p * N + a, s] = 1.0
    return [contact, intention, progress]


def sequence_preferences(order: list[int], step: float, wrong: float, stay: float) -> list[torch.Tensor]:
    """``C``: flat over contacts, ``stay`` on the stay intention, and over ``(p, a)`` the wanted transitions."""
    progress = torch.full((N * N,), wrong)
    progress[0] = 0.0
    previous = 0
    for k, target in enumerate(order):
        progress[previous * N + target] = step * (k + 1)
        previous = target
    intention = torch.zeros(N)
    intention[0] = stay
    return [torch.zeros(N), intention, progress]


def sequence_planner(
    model: DiscreteModel, horizon: int, gamma: float, contact, levels: HybridLevels, period: int
) -> HybridInterface:
    """The discrete level over the ``goal`` level: plans over the goals with ``horizon``-step policies of precision
    ``gamma`` every ``period`` steps, observing the level's evidence as the ``intention`` modality (once, through
    ``A_int``) and ``contact()`` ``(B,)`` as the ``contact`` one; the prior of each step is the policy average."""
    policies = Policies.enumerate([N], horizon)
    settings = DiscreteSettings(gamma=gamma, next_prior="policies")
    agent = DiscreteAgent(model, policies, list(MODALITIES), settings=settings, batch_size=levels.batch_size)
    return HybridInterface(agent, levels, {"goal": "intention"}, period=period, observe=lambda: {"contact": contact()})


def discrete_model(cfg: SequenceConfig) -> DiscreteModel:
    """``A``, ``B``, ``C``, ``D`` of the discrete level; the wanted order is in ``C`` only."""
    preferences = sequence_preferences(cfg.order, cfg.step_preference, cfg.wrong_preference, cfg.stay_preference)
    start = torch.zeros(N**3)
    start[state_index(0, 0, 0)] = 1.0
    A, B = sequence_likelihoods(cfg.touch_noise), [sequence_transitions(cfg.rho)]
    return DiscreteModel(A, B, preferences, [start], device=cfg.device)


def hybrid_arm(cfg: SequenceConfig) -> tuple[Unit, HybridLevels]:
    """The arm unit over the self and the three targets, and its ``goal`` level over the whole unit: *stay* and the
    copies (the discrete level sets its prior before the first step)."""
    joints = len(cfg.lengths)
    lengths = torch.tensor(cfg.lengths)
    posterior = torch.full((N, joints), cfg.pi_dynamics)  # Laplace precision of x'
    posterior[0] += cfg.proprio.pi_vel  # the self's velocity is observed
    intentions = with_stay(copy_intentions(N, joints, list(range(1, N))), first=True)
    goal = HybridLevel("goal", "arm", intentions, window=cfg.window, posterior_precision=posterior.reshape(-1))
    levels = HybridLevels([goal], {"arm": (N, joints)}, batch_size=cfg.batch_size)
    proprio, _, _ = proprio_pathway(cfg.proprio, cfg.dt, "arm", joints)
    vision = Likelihood(HandPositions(lengths, float(lengths.sum())), Precision(cfg.pi_visual, name="arm/vision"))
    arm = Unit(
        "arm",
        (N, joints),
        orders=2,
        init_state=torch.deg2rad(torch.tensor(cfg.arm_init_deg)).expand(N, joints),
        dynamics=levels.dynamics("arm"),
        dynamics_precision=Precision(cfg.pi_dynamics, name="arm/dynamics"),
        likelihoods={"proprio": proprio, "vision": vision},
        batch_size=cfg.batch_size,
    )
    return arm, levels
