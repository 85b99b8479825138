"""The agent of ``pick_and_place``: one IE module over the self and the ball, two hybrid levels, one discrete model.

As in ``fig:example_grasping`` the agent has a shallow structure, a single IE module that computes the hand (the
wrist's end) from the arm's joint angles, over two entities: the self (proprioception, its hand seen) and the
ball, whose configuration is the posture that would hold it (its hand seen at the ball). Two units:

* ``intrinsic``: the angles ``(E, L)`` of the arm and the fingers of each entity, ``L = 8``;
* ``extrinsic``: the hand position ``(E, 2)`` of each entity, linked to the angles by the forward kinematics
  of the arm (:class:`HandLink`: positions and, at two orders, velocities).

Two hybrid levels (:class:`~pcaif.hybrid.HybridLevels`), whose causes are the ``reach`` and ``grip`` modalities
of the discrete model (:mod:`.discrete`), linked by a :class:`~pcaif.hybrid.HybridInterface` that also observes
touch, the hand at the goal and the ball's state:

* ``reach`` on the extrinsic unit, over the hands of both entities: stay, the self's hand toward the ball's
  (``λ_ext``, the ball read as given), the self's hand toward the goal; capped at ``reach_speed``;
* ``grip`` on the intrinsic unit, over the self's four finger angles: open, closed (``λ_int``).

Positions are in arm lengths (plant units / ``body.length_unit``, the arm's length to the wrist's end), so that the
Jacobian of the hand is at most 1 (as ``affordances`` and ``sequence`` see the hand in units of the arm's reach).
"""

from __future__ import annotations

import torch
from torch import nn
from torch.func import jvp

from pcaif import Likelihood, Precision, Prior, Sensor, SensorMap, Unit
from pcaif.bodies import proprio_pathway
from pcaif.bodies.arm import ReachSensor
from pcaif.core import Intentions
from pcaif.hierarchy import JointLimits
from pcaif.hybrid import HybridAgent, HybridInterface, HybridLevel, HybridLevels, posture_intentions
from pcaif.kinematics import planar_forward_kinematics

from .config import ARM, FINGERS, PickAndPlaceConfig
from .discrete import discrete_agent

#: a ball out of reach is seen at this fraction of the reach, in its direction (``ReachSensor``): the hand that reaches
#: toward it keeps the arm bent (about 20° a joint if bent evenly) instead of stretched, where the hand's Jacobian has
#: no radial row and an intention toward a ball coming back in cannot fold the arm (seed 9 stayed stretched for 90 steps
#: while the ball passed into the reach; at 0.95 it is picked on that pass; 0.9 loses a ball that grazes the reach)
SEEN_REACH = 0.95
SELF, BALL = 0, 1  #: the entities
ENTITIES = 2
GRIP = slice(len(ARM), len(ARM) + len(FINGERS))  #: the finger joints


class HandLink(nn.Module):
    """The extrinsic unit's prior: the hand of every entity ``(B, E, 2)`` from its arm angles (``eq:kin_lkh`` for
    one IE module over the whole arm); with ``orders = 2`` also its velocity ``J θ'`` (a jvp), so that a hand's
    motion reaches the angles' motion directly.

    Args:
        lengths: ``(J,)`` the arm's links (model units), the first ``J`` angles of each entity.
    """

    def __init__(self, lengths: torch.Tensor, orders: int = 2):
        super().__init__()
        self.register_buffer("lengths", torch.as_tensor(lengths))
        self.orders = orders

    def hand(self, angles: torch.Tensor) -> torch.Tensor:
        return planar_forward_kinematics(angles[..., : len(self.lengths)], self.lengths.to(angles))[..., -1, :]

    def forward(self, beliefs) -> torch.Tensor:
        mu = beliefs["intrinsic"][0]  # (B, K, E, L)
        if self.orders == 1:
            return self.hand(mu[:, 0])
        position, velocity = jvp(self.hand, (mu[:, 0],), (mu[:, 1],))
        return torch.stack([position, velocity], dim=1)  # (B, 2, E, 2)


def reach_intentions(gain: float, goal: torch.Tensor) -> Intentions:
    """Over ``[self x, self y, ball x, ball y]`` (the hands of both entities): stay; the self's hand toward the
    ball's, ``i(x)_self = x_self + k (x_ball − x_self)``; toward the goal, ``x_self + k (goal − x_self)``. The
    ball's entries are kept by all three."""
    weights = torch.eye(4).expand(3, 4, 4).clone()
    biases = torch.zeros(3, 4)
    for m in (1, 2):
        weights[m, :2, :2] = (1 - gain) * torch.eye(2)
    weights[1, :2, 2:] = gain * torch.eye(2)
    biases[2, :2] = gain * goal
    return Intentions(weights, biases)


def hybrid_levels(cfg: PickAndPlaceConfig) -> HybridLevels:
    """The ``reach`` and ``grip`` levels (module docstring), compared every ``plan.window`` steps."""
    plan, pi_link = cfg.plan, cfg.ie.pi_extrinsic
    goal = torch.tensor(cfg.scene.goal) / cfg.body.unit_length()
    fingers = torch.deg2rad(torch.tensor([cfg.grasp.open_deg, cfg.grasp.closed_deg]))
    # Laplace precisions of x': Πₓ and the link's velocity error (hands), the ball's seen velocity, the observed joint
    # velocities (fingers)
    a = cfg.attractor
    pi_reach = torch.tensor([a.pi] * 2 + [a.pi_free + cfg.vision.pi_objects_vel] * 2) + (
        pi_link if cfg.ie.link_orders == 2 else 0.0
    )
    levels = [
        HybridLevel(
            "reach",
            "extrinsic",
            reach_intentions(plan.reach_gain, goal),
            window=plan.window,
            posterior_precision=pi_reach,
            max_speed=plan.reach_speed,
            targets=(2, 3),  # the ball's hand is read as given: the self's lag does not pull the ball's belief
        ),
        HybridLevel(
            "grip",
            "intrinsic",
            posture_intentions(fingers, gain=plan.grip_gain),
            window=plan.window,
            posterior_precision=cfg.posture.pi_dynamics + cfg.proprio.pi_vel,
            entries=(SELF, GRIP),
        ),
    ]
    links = len(cfg.body.spec())
    return HybridLevels(levels, {"intrinsic": (ENTITIES, links), "extrinsic": (ENTITIES, 2)}, batch_size=cfg.scenes)


def dynamics_precisions(cfg: PickAndPlaceConfig, links: int) -> tuple[Precision, Precision]:
    """``Πₓ`` of the intrinsic ``(1, E, L)`` and extrinsic ``(1, E, 2)`` units: the self's fingers and hand (the
    levels' intentions) ``posture.pi_dynamics`` and ``attractor.pi``; every other entry's "no motion"
    ``attractor.pi_free``."""
    pi_i = torch.full((1, ENTITIES, links), cfg.attractor.pi_free)
    pi_i[0, SELF, GRIP] = cfg.posture.pi_dynamics
    pi_e = torch.full((1, ENTITIES, 2), cfg.attractor.pi_free)
    pi_e[0, SELF] = cfg.attractor.pi
    return Precision(pi_i, name="intrinsic/dynamics"), Precision(pi_e, name="extrinsic/dynamics")


def body_units(cfg: PickAndPlaceConfig, levels: HybridLevels) -> tuple[Unit, Unit]:
    """The intrinsic and extrinsic units of both entities, linked by :class:`HandLink`."""
    body, scale = cfg.body.spec(), cfg.body.unit_length()
    links, batch = len(body), cfg.scenes
    arm = torch.tensor([link.length for link in body.links[: len(ARM)]]) / scale
    proprio, _, _ = proprio_pathway(cfg.proprio, cfg.dt, "intrinsic", links)
    pi_i, pi_e = dynamics_precisions(cfg, links)
    init = torch.deg2rad(torch.tensor(body.init_deg)).expand(ENTITIES, links).clone()
    limits = torch.deg2rad(torch.tensor(body.limits_deg))
    walls = Prior(Precision(cfg.joint_limits.pi, name="intrinsic/limits"), mean=JointLimits(limits[:, 0], limits[:, 1]))
    intrinsic = Unit(
        "intrinsic",
        (ENTITIES, links),
        init_state=init,
        likelihoods={"proprio": proprio},
        prior_x=walls if cfg.joint_limits.pi > 0 else None,
        dynamics=levels.dynamics("intrinsic"),
        dynamics_precision=pi_i,
        batch_size=batch,
    )
    link = HandLink(arm, cfg.ie.link_orders)
    hand = Likelihood(lambda x, v: x[:, SELF], Precision(cfg.vision.pi_links, name="extrinsic/hand"), linear=True)
    pi_ball = torch.tensor([cfg.vision.pi_objects, cfg.vision.pi_objects_vel]).view(2, 1)  # position, velocity
    ball = Likelihood(lambda x, v: x[:, BALL], Precision(pi_ball, name="extrinsic/ball"), linear=True)
    extrinsic = Unit(
        "extrinsic",
        (ENTITIES, 2),
        init_state=link.hand(init).detach(),
        prior_x=Prior(Precision(cfg.ie.pi_extrinsic, name="extrinsic/ie"), mean=link),
        likelihoods={"hand": hand, "ball": ball},
        dynamics=levels.dynamics("extrinsic"),
        dynamics_precision=pi_e,
        batch_size=batch,
    )
    return intrinsic, extrinsic


def pick_and_place_agent(cfg: PickAndPlaceConfig, outcomes) -> HybridAgent:
    """The hybrid agent; ``outcomes()`` gives the discrete observations ``{touch, at_goal, ball}`` ``(B,)``."""
    body, scale = cfg.body.spec(), cfg.body.unit_length()
    levels = hybrid_levels(cfg)
    units = body_units(cfg, levels)
    _, proprio_sensor, action_map = proprio_pathway(cfg.proprio, cfg.dt, "intrinsic", len(body))
    reach = SEEN_REACH * sum(link.length for link in body.links[: len(ARM)]) / scale  # the arm's length is 1
    sensors = [
        proprio_sensor,
        Sensor("grasp", "extrinsic", "hand", scale=1 / scale),
        ReachSensor(
            "ball", "extrinsic", "ball", orders=2, dt=cfg.dt, scale=1 / scale, reach=reach
        ),  # out of reach: inside the edge
    ]
    interface = HybridInterface(
        discrete_agent(cfg.plan, cfg.scenes, cfg.device),
        levels,
        {"reach": "reach", "grip": "grip"},
        period=cfg.plan.period,
        observe=outcomes,
    )
    return HybridAgent(
        list(units),
        levels=levels,
        interface=interface,
        dt=cfg.dt,
        sensors=SensorMap(sensors),
        action_map=action_map,
        dt_action=cfg.proprio.dt_action,
    )
