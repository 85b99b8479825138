"""The agent of ``tool_use``: an IE hierarchy over three pathways, a virtual level for the stick, two hybrid levels,
one discrete model (``fig:hhm``, ``fig:example_tool_use``).

The body's IE units (:func:`~pcaif.hierarchy.ie_units`) hold three entities, the pathways of ``fig:hhm``:

* the self (``SELF``): proprioception, every link end seen: the real arm;
* the arm with the tool held (``TOOL``): the stick's near end seen at its hand, its far end at its virtual level;
  before the grasp, the posture that would hold the stick; once the stick is held, the ``hold`` level pulls its angles
  to the real arm's, so that its virtual level's angle is the angle at which the real hand holds the stick;
* the arm-plus-tool chain (``BALL``): the ball seen at its virtual tip only: the posture that would put the stick's tip
  on the ball. Its virtual level keeps the tool pathway's angle and length (:class:`Follow`, the reference code's
  ``f_int``): it makes no distinction between the arm and the tool.

The virtual level (:func:`~pcaif.hierarchy.tools.virtual_units`) exists for the tool and ball pathways only: the
stick's ``[θ, l]`` relative to the hand, and its tip's frame. The length starts wrong (``tool.init_length``) and is
inferred from vision while the task runs. Every frame's orientation is kept a unit vector
(:class:`~pcaif.hierarchy.tools.OrientationNorm`): the ball pathway, pinned by nothing but the ball, otherwise
lengthens its chain by inflating its orientations (1.4 at its hand, measured) and its angles no longer reach the ball.

Two hybrid levels (:class:`~pcaif.hybrid.HybridLevels`):

* ``reach`` on the extrinsic unit, over the hand frames of the three pathways: stay; the real hand toward the tool
  pathway's hand (its position, ``λ_ext``); the real hand toward the ball pathway's hand (position and orientation);
* ``hold`` on the intrinsic unit, over the angles of the self and the tool pathway: stay; the tool pathway's angles
  toward the self's.

Both read their targets as given (``HybridLevel.targets``): the potential pathways' hands and the self's angles are
left to their own evidence. Without it, the self's hand pulled toward the ball pathway's pulled that one toward the
self's, and once the tip reached the ball the two hands' orientations parted (norms 1.22 and 0.67, the ball pathway's
virtual link stretched by 70–116 and its length belief at 169: ten seeds, measured).

Their causes are the ``reach`` and ``hold`` modalities of the discrete model (:mod:`.discrete`), linked by a
:class:`~pcaif.hybrid.HybridInterface` that also observes the grasp and the tip at the ball. Positions are in model
units (plant units / ``body.unit_length()``), the IE arm's convention.
"""

from __future__ import annotations

import dataclasses

import torch

from pcaif import Constraint, Likelihood, Precision, Sensor, SensorMap
from pcaif.bodies import proprio_pathway
from pcaif.core import Intentions
from pcaif.hierarchy import PlanarIE, ie_units
from pcaif.hierarchy.tools import Follow, OrientationNorm, VirtualLink, virtual_units
from pcaif.hybrid import HybridAgent, HybridInterface, HybridLevel, HybridLevels
from pcaif.kinematics import BodySpec

from .config import ToolUseConfig
from .discrete import discrete_agent
from .world import TOOL as STICK

SELF, TOOL, BALL = 0, 1, 2  #: the pathways (entities of the body's IE units)
ENTITIES = 3
HAND = 3  #: the wrist's link: its end holds the stick
VIRTUAL = (TOOL, BALL)  #: the pathways with a virtual level, in the order of the tool's units
ORIENTATION = slice(2, 4)
HAND_CHAIN = range(HAND + 1)  #: the arm's links
UNITS = ("intrinsic", "extrinsic", "tool_intrinsic", "tool_extrinsic")
#: the entries the levels' intentions read as given (``HybridLevel.targets``): the tool and ball pathways' hand frames
#: (``reach``) and the self's angles (``hold``)
FRAME = 4  #: entries of a hand frame: ``[x, y, cos φ, sin φ]``
REACH_TARGETS = tuple(e * FRAME + k for e in (TOOL, BALL) for k in range(FRAME))
HOLD_TARGETS = tuple(HAND_CHAIN)


def reach_intentions(gain: float) -> Intentions:
    """Over the hand frames ``[self, tool, ball] × [x, y, cos φ, sin φ]``: stay; the self's hand position toward the tool
    pathway's, ``p_self + k (p_tool − p_self)``; the self's hand frame (position and orientation) toward the ball
    pathway's. The other pathways' entries are kept by all three."""
    weights = torch.eye(12).expand(3, 12, 12).clone()
    for m, source, entries in ((1, TOOL, range(2)), (2, BALL, range(4))):
        for j in entries:
            weights[m, j, j] = 1 - gain
            weights[m, j, 4 * source + j] = gain
    return Intentions(weights, torch.zeros(3, 12))


def dynamics_precisions(cfg: ToolUseConfig, links: int) -> tuple[Precision, Precision, Precision]:
    """``Πₓ`` of the intrinsic ``(1, E, L)``, extrinsic ``(1, E, L, 4)`` and the tool's intrinsic ``(1, E_v, 2)`` units:
    the levels' moved entries, the tool pathway's angles ``tool.pi_hold`` and the self's hand frame ``attractor.pi``;
    every other angle and position ``attractor.pi_free``, orientation ``attractor.pi_orientation``; the tool's
    ``[θ, l]`` ``tool.pi_dynamics``."""
    a = cfg.attractor
    pi_i = torch.full((1, ENTITIES, links), a.pi_free)
    pi_i[0, TOOL] = cfg.tool.pi_hold
    pi_e = torch.full((1, ENTITIES, links, 4), a.pi_free)
    pi_e[..., ORIENTATION] = a.pi_orientation
    pi_e[0, SELF, HAND] = a.pi
    pi_t = torch.full((1, len(VIRTUAL), 2), cfg.tool.pi_dynamics)
    return (
        Precision(pi_i, name="intrinsic/dynamics"),
        Precision(pi_e, name="extrinsic/dynamics"),
        Precision(pi_t, name="tool_intrinsic/dynamics"),
    )


def hold_intentions(gain: float) -> Intentions:
    """Over the angles ``[self, tool] × links``: stay; the tool pathway's angles toward the self's,
    ``θ_tool + k (θ_self − θ_tool)`` (the arm holding the stick is the real arm). The self's are kept by both."""
    n = len(HAND_CHAIN)
    weights = torch.eye(2 * n).expand(2, 2 * n, 2 * n).clone()
    weights[1, n:, n:] = (1 - gain) * torch.eye(n)
    weights[1, n:, :n] = gain * torch.eye(n)
    return Intentions(weights, torch.zeros(2, 2 * n))


def hybrid_levels(cfg: ToolUseConfig, pi_i: Precision, pi_e: Precision) -> HybridLevels:
    """The ``reach`` and ``hold`` levels (module docstring), compared every ``plan.window`` steps."""
    links = len(cfg.body.spec())
    # the Laplace precisions of x': Πₓ and the IE link's velocity error (frames; the angles of the tool pathway),
    # the observed joint velocities (the self's angles)
    pi_reach = pi_e.value[0, :, HAND].reshape(-1) + cfg.ie.pi_extrinsic
    pi_hold = pi_i.value[0, :2].clone()
    pi_hold[SELF] += cfg.proprio.pi_vel
    pi_hold[TOOL] += cfg.ie.pi_extrinsic
    levels = [
        HybridLevel(
            "reach",
            "extrinsic",
            reach_intentions(cfg.plan.reach_gain),
            window=cfg.plan.window,
            posterior_precision=pi_reach,
            entries=(slice(None), HAND, slice(None)),
            targets=REACH_TARGETS,
        ),
        HybridLevel(
            "hold",
            "intrinsic",
            hold_intentions(cfg.tool.hold_gain),
            window=cfg.plan.window,
            posterior_precision=pi_hold.reshape(-1),
            entries=(slice(SELF, TOOL + 1), slice(None)),
            targets=HOLD_TARGETS,
        ),
    ]
    shapes = {"intrinsic": (ENTITIES, links), "extrinsic": (ENTITIES, links, 4)}
    return HybridLevels(levels, shapes, batch_size=cfg.scenes)


def tool_units(cfg: ToolUseConfig, ie: PlanarIE, init: torch.Tensor, scale: float, pi_t: Precision):
    """The virtual level of the tool and ball pathways: ``[θ, l]`` from ``θ = 0`` and the believed length, the tip's
    frame seen at the stick's far end (tool pathway) and at the ball (ball pathway)."""
    link = VirtualLink("extrinsic", *UNITS[2:], parent=HAND, entities=VIRTUAL, orders=cfg.ie.link_orders)
    pi = torch.tensor([cfg.tool.pi_vision, cfg.vision.pi_objects_vel]).view(2, 1)
    tip = Likelihood(lambda x, v: x[:, 0, :2], Precision(pi, name="tool_extrinsic/tip"), linear=True)
    ball = Likelihood(lambda x, v: x[:, 1, :2], Precision(pi, name="tool_extrinsic/ball"), linear=True)
    keep = Follow((1, slice(None)), (0, slice(None)), cfg.tool.keep_gain)  # the ball pathway keeps the tool's [θ, l]
    init_tool = torch.tensor([[0.0, cfg.tool.init_length / scale]] * len(VIRTUAL))
    return virtual_units(
        link,
        init_tool,
        ie.chain_from_angles(init).detach(),
        Precision(cfg.ie.pi_extrinsic, name="tool_extrinsic/ie"),
        intrinsic={"dynamics": keep, "dynamics_precision": pi_t},
        extrinsic={"likelihoods": {"tip": tip, "ball": ball}, "constraints": unit_orientations(cfg, "tool_extrinsic")},
        batch_size=cfg.scenes,
    )


def sensors(cfg: ToolUseConfig, proprio_sensor: Sensor, scale: float) -> SensorMap:
    """Proprioception, the self's link ends, the stick's near end (tool pathway's hand), its far end and the ball."""
    seen = {"dt": cfg.dt, "scale": 1 / scale, "orders": 2}
    return SensorMap(
        [
            proprio_sensor,
            Sensor("ends", "extrinsic", "vision", scale=1 / scale),
            Sensor(STICK, "extrinsic", "stick", **seen),
            Sensor(f"{STICK}_tip", "tool_extrinsic", "tip", **seen),
            Sensor("ball", "tool_extrinsic", "ball", **seen),
        ]
    )


def unit_orientations(cfg: ToolUseConfig, unit: str) -> dict[str, Constraint]:
    """The constraint that the frames' orientations of ``unit`` are unit vectors (:class:`OrientationNorm`), with
    precision ``tool.pi_orientation_norm``."""
    norm = Precision(cfg.tool.pi_orientation_norm, name=f"{unit}/unit_orientation")
    return {"unit_orientation": Constraint(OrientationNorm(unit), norm)}


def tool_use_agent(cfg: ToolUseConfig, outcomes) -> HybridAgent:
    """The hybrid agent; ``outcomes()`` gives the discrete observations ``{grasped, tip}`` ``(B,)``."""
    body, scale = cfg.body.spec(), cfg.body.unit_length()
    links = len(body)
    ie = PlanarIE(BodySpec([dataclasses.replace(link, length=link.length / scale) for link in body.links]))
    pi_i, pi_e, pi_t = dynamics_precisions(cfg, links)
    levels = hybrid_levels(cfg, pi_i, pi_e)
    proprio, proprio_sensor, action_map = proprio_pathway(cfg.proprio, cfg.dt, "intrinsic", links)
    vision = Likelihood(lambda x, v: x[:, SELF, :, :2], Precision(cfg.vision.pi_links, name="extrinsic/vision"), linear=True)
    pi_stick = torch.tensor([cfg.tool.pi_vision, cfg.vision.pi_objects_vel]).view(2, 1)
    stick = Likelihood(lambda x, v: x[:, TOOL, HAND, :2], Precision(pi_stick, name="extrinsic/stick"), linear=True)
    init = torch.deg2rad(torch.tensor(body.init_deg)).expand(ENTITIES, links)
    unit_i, unit_e = ie_units(
        ie,
        init.clone(),
        Precision(cfg.ie.pi_extrinsic, name="extrinsic/ie"),
        link_orders=cfg.ie.link_orders,
        intrinsic={"likelihoods": {"proprio": proprio}, "dynamics": levels.dynamics("intrinsic"), "dynamics_precision": pi_i},
        extrinsic={
            "likelihoods": {"vision": vision, "stick": stick},
            "constraints": unit_orientations(cfg, "extrinsic"),
            "dynamics": levels.dynamics("extrinsic"),
            "dynamics_precision": pi_e,
        },
        batch_size=cfg.scenes,
    )
    tool_i, tool_e = tool_units(cfg, ie, init, scale, pi_t)
    interface = HybridInterface(
        discrete_agent(cfg.plan, cfg.scenes, cfg.device),
        levels,
        {"reach": "reach", "hold": "hold"},
        period=cfg.plan.period,
        observe=outcomes,
    )
    return HybridAgent(
        [unit_i, unit_e, tool_i, tool_e],
        levels=levels,
        interface=interface,
        dt=cfg.dt,
        sensors=sensors(cfg, proprio_sensor, scale),
        action_map=action_map,
        dt_action=cfg.proprio.dt_action,
        substeps=cfg.integrator.substeps,
        integrator=cfg.integrator.make_integrator(),
    )
