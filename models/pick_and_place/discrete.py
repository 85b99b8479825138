"""The discrete model of ``pick_and_place``: where the hand goes, what the fingers do, where the hand is, the ball.

One factor over the joint state ``s = (i, g, w, b)`` (54 states), because its transitions couple the parts (the
ball is picked only by closing the open hand *at the ball*, placed only by opening it *at the goal*), which a
product of independent factors' ``B`` cannot say:

* ``i`` the hand's intention {stay, to ball, to goal} and ``g`` the grip {open, closed}: set by the controls,
  ``i ← u_i``, ``g ← u_g`` (6 joint controls);
* ``w`` where the hand is {away, at the ball, at the goal}: a period moving toward the ball (or the goal) gets
  there with probability ``arrive``; staying lets a free ball roll off (1/2);
* ``b`` the ball {free, held, placed}: closing the open hand at the ball while keeping to it picks it
  (``grasp_success``); opening the hand that holds it places it at the goal, and drops it elsewhere.

Outcomes: the causes of the two hybrid levels, ``reach`` (from ``i``) and ``grip`` (from ``g``), observed as
their accumulated evidence; ``touch`` (the ball in the hand's grasp radius: ``w`` at the ball, or the ball held),
``at_goal`` and ``ball`` (the plant's grasp state), observed as indices. ``C`` prefers the ball held, and placed
more, and a little the open hand, which decides only when nothing else does (after placing, it keeps the hand
from closing on the ball again).
"""

from __future__ import annotations

import itertools

import torch

from pcaif.discrete import DiscreteAgent, DiscreteModel, DiscreteSettings, Policies, noisy_outcome

from .config import PlanSettings

INTENTIONS = ("stay", "to ball", "to goal")  #: the hand's intentions: the ``reach`` level's, in this order
GRIPS = ("open", "closed")  #: the fingers' intentions: the ``grip`` level's
PLACES = ("away", "at ball", "at goal")
BALL = ("free", "held", "placed")
STAY, TO_BALL, TO_GOAL = range(3)
OPEN, CLOSED = range(2)
AWAY, AT_BALL, AT_GOAL = range(3)
FREE, HELD, PLACED = range(3)
SHAPE = (len(INTENTIONS), len(GRIPS), len(PLACES), len(BALL))
STATES = list(itertools.product(*[range(n) for n in SHAPE]))  #: ``(i, g, w, b)`` of each joint state
MODALITIES = ("reach", "grip", "touch", "at_goal", "ball")
OBSERVATION_NOISE = 0.01  #: probability of the wrong outcome of ``touch``, ``at_goal`` and ``ball``
REST = 0.5  #: ``C`` of the open grip: a slight preference for the hand at rest


def index(i: int, g: int, w: int, b: int) -> int:
    """The joint state's index of ``(i, g, w, b)``."""
    return ((i * SHAPE[1] + g) * SHAPE[2] + w) * SHAPE[3] + b


def next_place(i: int, w: int, b: int, arrive: float) -> dict[int, float]:
    """``p(w' | i' = i, w, b)``: a held ball goes where the hand goes, a free one may roll off a hand that stays."""
    if b == HELD:
        w = AT_BALL if w == AWAY else w  # the hand holding the ball is at it
        if i == TO_GOAL and w != AT_GOAL:
            return {AT_GOAL: arrive, w: 1 - arrive}
        return {w: 1.0}
    if i == STAY:
        return {AWAY: 0.5, AT_BALL: 0.5} if w == AT_BALL and b == FREE else {w: 1.0}
    target = AT_BALL if i == TO_BALL and b == FREE else AT_GOAL  # a placed ball lies at the goal
    return {target: 1.0} if w == target else {target: arrive, AWAY: 1 - arrive}


def next_ball(b: int, w: int, g: int, i_next: int, g_next: int, success: float) -> dict[int, float]:
    """``p(b' | b, w, g, i', g')``: picked by closing the open hand at the ball while it keeps to the ball (the
    fingers take a period to close around a moving ball), placed or dropped by opening the hand that holds it."""
    if b == FREE and w == AT_BALL and g == OPEN and i_next == TO_BALL and g_next == CLOSED:
        return {HELD: success, FREE: 1 - success}
    if b == HELD and g_next == OPEN:
        return {PLACED if w == AT_GOAL else FREE: 1.0}
    return {b: 1.0}


def transitions(plan: PlanSettings) -> torch.Tensor:
    """``B[s', s, u]`` ``(54, 54, 6)``, ``u = u_i · 2 + u_g``."""
    n = len(STATES)
    B = torch.zeros(n, n, len(INTENTIONS) * len(GRIPS))
    for s, (_, g, w, b) in enumerate(STATES):  # the intention i' is the control's, whatever i was
        for u_i, u_g in itertools.product(range(len(INTENTIONS)), range(len(GRIPS))):
            for w2, pw in next_place(u_i, w, b, plan.arrive).items():
                for b2, pb in next_ball(b, w, g, u_i, u_g, plan.grasp_success).items():
                    B[index(u_i, u_g, w2, b2), s, u_i * len(GRIPS) + u_g] += pw * pb
    return B


def likelihoods(plan: PlanSettings) -> list[torch.Tensor]:
    """``A`` of ``MODALITIES``, each ``(O, 54)``."""
    counts = (len(INTENTIONS), len(GRIPS), 2, 2, len(BALL))
    A = [torch.zeros(o, len(STATES)) for o in counts]
    for s, (i, g, w, b) in enumerate(STATES):
        touch = w == AT_BALL or b == HELD or (b == PLACED and w == AT_GOAL)
        outcomes = (i, g, int(touch), int(w == AT_GOAL), b)
        noise = (plan.cause_noise, plan.cause_noise, OBSERVATION_NOISE, OBSERVATION_NOISE, OBSERVATION_NOISE)
        for m, (o, e) in enumerate(zip(outcomes, noise, strict=True)):
            A[m][:, s] = noisy_outcome(counts[m], o, e)
    return A


def preferences(plan: PlanSettings) -> list[torch.Tensor]:
    """``C``: the ball held ``held_preference``, placed ``placed_preference``; ``REST`` for the open grip."""
    C = [torch.zeros(a.shape[0]) for a in likelihoods(plan)]
    C[1][OPEN] = REST
    C[-1] = torch.tensor([0.0, plan.held_preference, plan.placed_preference])
    return C


def initial_state() -> torch.Tensor:
    """``D``: the hand staying, open, with the ball free; where it is, mostly away (read from touch and at_goal)."""
    D = torch.zeros(len(STATES))
    for w, p in ((AWAY, 0.8), (AT_BALL, 0.1), (AT_GOAL, 0.1)):
        D[index(STAY, OPEN, w, FREE)] = p
    return D


def discrete_agent(plan: PlanSettings, batch_size: int, device: str = "cpu") -> DiscreteAgent:
    """The discrete agent over :func:`transitions`, :func:`likelihoods`, :func:`preferences` and :func:`initial_state`,
    with every ``horizon``-step policy; the prior of each step is the policy average (what a hybrid interface needs)."""
    model = DiscreteModel(likelihoods(plan), [transitions(plan)], preferences(plan), [initial_state()], device=device)
    settings = DiscreteSettings(gamma=plan.gamma, inference="exact", next_prior="policies")
    policies = Policies.enumerate([len(INTENTIONS) * len(GRIPS)], plan.horizon)
    return DiscreteAgent(model, policies, list(MODALITIES), settings=settings, batch_size=batch_size).to(device)
