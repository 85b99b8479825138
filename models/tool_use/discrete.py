"""The discrete model of ``tool_use``: where the hand goes, whether the stick is held, whether its tip is at the ball.

One factor over the joint state ``s = (i, t, w)`` (12 states), because its transitions couple the parts (the stick is
grasped only by reaching for it, and its tip brought to the ball only once it is held), which a product of
independent factors' ``B`` cannot say:

* ``i`` the hand's intention {stay, to tool, to ball}: set by the control, ``i ← u`` (3 controls);
* ``t`` the stick {free, held}: a period reaching for the free stick grasps it with probability ``grasp``; it is
  never let go;
* ``w`` the stick's tip {away, at the ball}: a period bringing the held stick's tip toward the ball gets it there
  with probability ``arrive`` and keeps it there; staying lets the moving ball roll off (1/2); else it is away.

Outcomes: the cause of the hybrid level ``reach`` (from ``i``), observed as its accumulated evidence; ``grasped``
(the plant's grasp) and ``tip`` (the tip within the reach radius of the ball), observed as indices. ``C`` prefers the
stick held, and its tip at the ball more. There is no outcome for the hand at the stick: the grasp is the contact.
"""

from __future__ import annotations

import itertools

import torch

from pcaif.discrete import DiscreteAgent, DiscreteModel, DiscreteSettings, Policies, noisy_outcome

from .config import PlanSettings

INTENTIONS = ("stay", "to tool", "to ball")  #: the hand's intentions: the ``reach`` level's, in this order
TOOL_STATES = ("free", "held")
TIP_STATES = ("away", "at ball")
STAY, TO_TOOL, TO_BALL = range(3)
FREE, HELD = range(2)
AWAY, AT_BALL = range(2)
SHAPE = (len(INTENTIONS), len(TOOL_STATES), len(TIP_STATES))
STATES = list(itertools.product(*[range(n) for n in SHAPE]))  #: ``(i, t, w)`` of each joint state
MODALITIES = ("reach", "hold", "grasped", "tip")
OBSERVATION_NOISE = 0.05  #: probability of the wrong outcome of ``grasped`` and ``tip``


def index(i: int, t: int, w: int) -> int:
    """The joint state's index of ``(i, t, w)``."""
    return (i * SHAPE[1] + t) * SHAPE[2] + w


def next_tool(t: int, i_next: int, grasp: float) -> dict[int, float]:
    """``p(t' | t, i')``: reaching for the free stick grasps it with probability ``grasp``; held stays held."""
    if t == FREE and i_next == TO_TOOL:
        return {HELD: grasp, FREE: 1 - grasp}
    return {t: 1.0}


def next_tip(w: int, t: int, i_next: int, arrive: float) -> dict[int, float]:
    """``p(w' | w, t, i')``: the held stick's tip goes to the ball when brought there, rolls off a tip that stays."""
    if i_next == TO_BALL and t == HELD:
        return {AT_BALL: 1.0} if w == AT_BALL else {AT_BALL: arrive, AWAY: 1 - arrive}
    if i_next == STAY and w == AT_BALL:
        return {AT_BALL: 0.5, AWAY: 0.5}
    return {AWAY: 1.0}


def transitions(plan: PlanSettings) -> torch.Tensor:
    """``B[s', s, u]`` ``(12, 12, 3)``."""
    n = len(STATES)
    B = torch.zeros(n, n, len(INTENTIONS))
    for s, (_, t, w) in enumerate(STATES):
        for u in range(len(INTENTIONS)):
            for t2, pt in next_tool(t, u, plan.grasp).items():
                for w2, pw in next_tip(w, t, u, plan.arrive).items():
                    B[index(u, t2, w2), s, u] += pt * pw
    return B


def likelihoods(plan: PlanSettings) -> list[torch.Tensor]:
    """``A`` of ``MODALITIES``, each ``(O, 12)``: ``reach`` from ``i``, ``hold`` (the ``hold`` level's intentions: stay,
    hold) and ``grasped`` from ``t``, ``tip`` from ``w``."""
    counts = (len(INTENTIONS), len(TOOL_STATES), len(TOOL_STATES), len(TIP_STATES))
    noise = (plan.cause_noise, plan.cause_noise, OBSERVATION_NOISE, OBSERVATION_NOISE)
    A = [torch.zeros(o, len(STATES)) for o in counts]
    for s, (i, t, w) in enumerate(STATES):
        for m, o in enumerate((i, t, t, w)):
            A[m][:, s] = noisy_outcome(counts[m], o, noise[m])
    return A


def preferences(plan: PlanSettings) -> list[torch.Tensor]:
    """``C``: the stick held ``held_preference``, its tip at the ball ``tip_preference``."""
    return [
        torch.zeros(len(INTENTIONS)),
        torch.zeros(len(TOOL_STATES)),
        torch.tensor([0.0, plan.held_preference]),
        torch.tensor([0.0, plan.tip_preference]),
    ]


def initial_state() -> torch.Tensor:
    """``D``: the hand staying, the stick free, its tip away from the ball."""
    D = torch.zeros(len(STATES))
    D[index(STAY, FREE, AWAY)] = 1.0
    return D


def discrete_agent(plan: PlanSettings, batch_size: int, device: str = "cpu") -> DiscreteAgent:
    """The discrete agent over :func:`transitions`, :func:`likelihoods`, :func:`preferences` and :func:`initial_state`,
    with every ``horizon``-step policy; the prior of each step is the policy average (what a hybrid interface needs)."""
    model = DiscreteModel(likelihoods(plan), [transitions(plan)], preferences(plan), [initial_state()], device=device)
    settings = DiscreteSettings(gamma=plan.gamma, inference="exact", next_prior="policies")
    policies = Policies.enumerate([len(INTENTIONS)], plan.horizon)
    return DiscreteAgent(model, policies, list(MODALITIES), settings=settings, batch_size=batch_size).to(device)
