"""The IE-arm agent: a body, targets to reach and obstacles to avoid, as one agent and its plant.

Two units over the whole body (``pcaif.hierarchy``): intrinsic angles ``(1, L)`` with proprioception,
and extrinsic frames ``(1, L, 4)`` linked to them by ``eq:kin_lkh``. The extrinsic unit's hidden causes
are the positions of the targets and obstacles ``(C, 2)`` as paths ``[v, v']`` (seen by vision); its
dynamics pull chosen links to the targets and push every link out of the obstacles. Positions are in
model units (the plant's divided by ``body.length_unit``), so that precisions and gains are of order one.

Example:
    >>> from pcaif.bodies import IEArmSettings, build_ie_arm
    >>> arm = IEArmSettings(targets=[{"name": "ball", "start": [200.0, 150.0]}])
    >>> agent, plant, links = build_ie_arm(arm)
    >>> links
    [3]
"""

from __future__ import annotations

import copy
import dataclasses
import math
import warnings
from collections.abc import Sequence
from typing import NamedTuple

import torch
from torch import nn

from ..core import Agent, Constraint, Likelihood, Precision, Prior, Sensor, SensorMap
from ..core.errors import check_tensor
from ..core.integrators import _finite, per_agent_hessian
from ..core.settings import ConfigError, IntegratorSettings, Settings
from ..core.unit import flatten_beliefs
from ..core.update import leaves
from ..hierarchy import (
    ExtrinsicAttractor,
    JointLimits,
    ObstacleDepth,
    PlanarIE,
    PostureAttractor,
    PostureLimits,
    PosturePath,
    PosturePlan,
    PosturePlanner,
    PostureReach,
    Repulsion,
    SumDynamics,
    TrackVelocity,
    bent_posture,
    ie_units,
    sampled_posture,
)
from ..kinematics import BodySpec, LinkSpec, chain
from ..plants import ArmWorld, ObjectSpec, TorqueArm
from .proprio import ActuatorSettings, ProprioSettings, proprio_noise, proprio_pathway

__all__ = [
    "OBSTACLE_RADIUS",
    "AttractorSettings",
    "BodySettings",
    "IEArm",
    "IEArmSettings",
    "IELinkSettings",
    "JointLimitSettings",
    "ObstacleConstraintSettings",
    "PlannerSettings",
    "PostureSettings",
    "RepulsionSettings",
    "VisionSettings",
    "build_ie_arm",
    "curvature_substeps",
    "ie_integrator",
    "ie_proprio",
    "scene_specs",
    "start_at",
]

OBSTACLE_RADIUS = 30.0  #: an obstacle's radius (plant units) when its spec gives none
#: the largest ``δ λ_max`` an Euler substep takes when the substeps are chosen from the curvature: at 1 or less
#: the linearised step's factor ``1 − δλ`` of every mode lies in ``[0, 1)``, so no mode overshoots; below 2 a
#: mode is only stable, and rings (``docs/scaling.md``)
STABLE_STEP = 1.0
MAX_SUBSTEPS = 64  #: the most substeps chosen from the curvature; a stiffer agent warns (use the implicit integrator)


@dataclasses.dataclass
class BodySettings(Settings):
    """The body: a serial chain (``lengths``, ``init_deg``, ``limits_deg``) or, when ``links`` is given, a tree.

    Attributes:
        links: ``[{name, parent, length, init_deg, limits_deg}]`` (:class:`~pcaif.kinematics.LinkSpec`).
        length_unit: plant units per model unit (0: the mean link length). Every extrinsic quantity is
            divided by it, so that a link's length in model units is about 1 and the IE gradient on an
            angle (``∝ l ε``) is as strong as the one on a position (``∝ ε``).
    """

    lengths: list[float] = dataclasses.field(default_factory=lambda: [100.0, 140.0, 180.0, 80.0])
    init_deg: list[float] = dataclasses.field(default_factory=lambda: [30.0, 30.0, 30.0, 30.0])
    limits_deg: list[list[float]] = dataclasses.field(default_factory=list)
    links: list[dict] = dataclasses.field(default_factory=list)
    length_unit: float = 0.0

    def check(self) -> None:
        self.require_nonnegative("length_unit")
        self.spec()  # raises on a bad spec

    def spec(self) -> BodySpec:
        """The validated :class:`~pcaif.kinematics.BodySpec`."""
        try:
            if self.links:
                return BodySpec([LinkSpec(**link) for link in self.links])
            return chain(self.lengths, self.init_deg, self.limits_deg or None)
        except (TypeError, ValueError) as err:
            raise ConfigError(f"links: {err}") from None

    def unit_length(self) -> float:
        """Plant units per model unit."""
        body = self.spec()
        return self.length_unit if self.length_unit > 0 else float(sum(body.lengths)) / len(body)


@dataclasses.dataclass
class IELinkSettings(Settings):
    """The IE link ``x_e = T(x_i)ᵀ x_e⁽ᵖᵃʳᵉⁿᵗ⁾`` (``eq:kin_lkh``, :class:`~pcaif.hierarchy.IELink`).

    Attributes:
        pi_extrinsic: its precision ``Π_e``.
        link_orders: 2 links the extrinsic velocities to the intrinsic ones too; 1 is the paper's.
    """

    pi_extrinsic: float = 0.75
    link_orders: int = 2

    def check(self) -> None:
        self.require_positive("pi_extrinsic")
        if self.link_orders not in (1, 2):
            raise ConfigError(f"link_orders must be 1 or 2, got {self.link_orders}")


@dataclasses.dataclass
class VisionSettings(Settings):
    """What the extrinsic unit sees.

    Attributes:
        pi_links: precision of the observed link positions.
        pi_objects, pi_objects_vel: of the observed object positions and velocities (the hidden causes).
        cause_rate: relative step size of the causes' update (see :class:`pcaif.Unit`).
    """

    pi_links: float = 0.4
    pi_objects: float = 4.0
    pi_objects_vel: float = 1.0
    cause_rate: float = 1.0

    def check(self) -> None:
        self.require_positive("pi_links", "pi_objects", "pi_objects_vel", "cause_rate")


@dataclasses.dataclass
class AttractorSettings(Settings):
    """The extrinsic attractor that pulls chosen links to their targets (:class:`~pcaif.hierarchy.ExtrinsicAttractor`).

    Attributes:
        gain: its gain; max_speed: its speed cap (0: the pull stays linear).
        pi: ``Πₓ`` of the attracted links' positions.
        pi_free: ``Πₓ`` of the other links' positions, whose dynamics say "no motion" unless a
            repulsion acts: a small value lets the chain follow the attracted links.
        pi_orientation: ``Πₓ`` of every link's orientation (no motion): it damps the otherwise free
            orientation entries of the extrinsic frames.
    """

    gain: float = 0.35
    max_speed: float = 0.0
    pi: float = 1.6
    pi_free: float = 0.1
    pi_orientation: float = 0.2

    def check(self) -> None:
        self.require_positive("pi", "pi_free", "pi_orientation")
        self.require_nonnegative("gain", "max_speed")


@dataclasses.dataclass
class PostureSettings(Settings):
    """The intrinsic intention (:mod:`pcaif.hierarchy.posture`): a potential posture ``θ*`` (a hidden cause of
    the intrinsic unit) whose forward kinematics put each target's link on it, and an attractor of the angles
    toward it. When ``enabled``, it replaces the extrinsic attractor of the targets.

    Every value is dimensionless or per unit time: the reach error is in units of the link's reach, angles
    are in radians.

    Attributes:
        enabled: reach through the potential posture instead of pulling the hand.
        pi: precision of the reach error ``(x(θ*)ⱼ − v) / R``.
        rate: the cause rate of ``θ*`` (how fast the inverse kinematics runs, relative to the states).
        gain, max_speed: the attractor ``k (θ* − θ)``, no velocity-driven joint faster than ``max_speed`` rad
            per unit time (0: no cap). Torque-driven joints are capped by their actuator instead, at the
            speed they can brake from with ``braking`` times its largest deceleration ``g · limit / I``
            (``max_speed`` does not apply to them: a set speed would ignore the declared actuator).
        pi_dynamics: ``Πₓ`` of the angles' velocity prior (the attractor); for torque joints, of their acceleration prior.
        damping_ratio: ``ζ`` of torque-driven joints. A torque sets an acceleration, so their intention is
            second order (:class:`~pcaif.hierarchy.TrackVelocity`): ``θ'' = λ (f − θ')`` with ``f`` the attractor
            above and ``λ = 4 ζ² · gain``, a spring of ``ω_n = 2ζ · gain`` with damping ratio ``ζ`` (for the
            linear pull).
        pi_limits: precision of the wall that keeps ``θ*`` inside the joint limits.
        samples: random postures among which ``θ*`` starts at the best for the initial targets (0: bent).
    """

    enabled: bool = False
    pi: float = 1.0
    rate: float = 1.0
    gain: float = 0.5
    max_speed: float = 0.3
    pi_dynamics: float = 1.0
    pi_limits: float = 10.0
    samples: int = 256
    braking: float = 0.2
    damping_ratio: float = 0.75

    def check(self) -> None:
        self.require_positive("pi", "rate", "gain", "pi_dynamics", "braking", "damping_ratio")
        self.require_nonnegative("pi_limits", "samples", "max_speed")


@dataclasses.dataclass
class RepulsionSettings(Settings):
    """The repulsion of every link from each obstacle (:class:`~pcaif.hierarchy.Repulsion`).

    Attributes:
        gain: its gain; margin: added to an obstacle's radius (plant units).
    """

    gain: float = 1.0
    margin: float = 20.0

    def check(self) -> None:
        self.require_nonnegative("gain", "margin")


@dataclasses.dataclass
class JointLimitSettings(Settings):
    """A prior that keeps the believed angles inside the body's ``limits_deg`` (:class:`~pcaif.hierarchy.JointLimits`).

    Attributes:
        pi: its precision; 0 leaves the angles unconstrained.
    """

    pi: float = 0.0

    def check(self) -> None:
        self.require_nonnegative("pi")


@dataclasses.dataclass
class ObstacleConstraintSettings(Settings):
    """A :class:`~pcaif.Constraint` that no link lies within ``margin`` of an obstacle's edge
    (:class:`~pcaif.hierarchy.ObstacleDepth`).

    Attributes:
        pi: its precision; 0 leaves it out, so that only the repulsion acts.
        margin: plant units added to an obstacle's radius.
        sources: where the depth is measured: the extrinsic ``frames`` and/or the forward kinematics
            of the ``angles``.
        orders: 2 also constrains the motion (the depth's rate of change), with precision ``pi_vel``
            (0: ``pi``).
    """

    pi: float = 0.0
    margin: float = 40.0
    sources: list[str] = dataclasses.field(default_factory=lambda: ["frames", "angles"])
    orders: int = 2
    pi_vel: float = 0.0

    def check(self) -> None:
        self.require_nonnegative("pi", "pi_vel", "margin")
        if self.orders not in (1, 2):
            raise ConfigError(f"orders must be 1 or 2, got {self.orders}")
        unknown = set(self.sources) - set(ObstacleDepth.SOURCES)
        if unknown or not self.sources:
            raise ConfigError(f"sources must be some of {list(ObstacleDepth.SOURCES)}, got {self.sources}")


@dataclasses.dataclass
class PlannerSettings(Settings):
    """A path of postures around the obstacles, planned before moving and followed by the angles.

    With ``enabled`` and obstacles in the scene, :class:`~pcaif.hierarchy.PosturePlanner` plans once,
    from the initial beliefs about the target and the obstacles (so neither a moving target nor a moving
    obstacle is followed; one target), and the intrinsic unit follows the path
    (:class:`~pcaif.hierarchy.PosturePath`) instead of the extrinsic attractor pulling the hand.

    Attributes:
        enabled: plan when there are obstacles.
        margin: the plan penalises passes narrower than this from the obstacles' edges (plant units).
        speed: along the path (radians per unit time); gain: of the follower; pi: its precision.
        waypoints, samples, restarts, iters: the plan's steps, the postures checked per step, its
            starting paths and its Adam steps.
    """

    enabled: bool = False
    margin: float = 30.0
    speed: float = 0.1
    gain: float = 1.0
    pi: float = 1.0
    waypoints: int = 40
    samples: int = 6
    restarts: int = 12
    iters: int = 300

    def check(self) -> None:
        self.require_at_least(1, "waypoints", "samples", "restarts", "iters")
        self.require_nonnegative("margin")
        self.require_positive("speed", "gain", "pi")


def ie_integrator() -> IntegratorSettings:
    """The IE arms' integrator: Euler steps of ``dt`` 0.3, as many substeps a plant step as the curvature asks
    (``substeps`` 0: :func:`curvature_substeps`)."""
    return IntegratorSettings(substeps=0)


def curvature_substeps(agent: Agent, obs: dict[str, torch.Tensor], dt: float) -> int:
    """The fewest Euler substeps ``K`` of a plant step ``dt`` with ``(dt / K) λ_max ≤ STABLE_STEP``.

    ``λ_max`` is the largest eigenvalue of ``R^½ H R^½`` over the batch, ``H`` each agent's Hessian of ``F``
    in its beliefs at their current values and the observation ``obs`` (nothing is stored), ``R`` the rate of
    each belief (1, or its unit's ``cause_rate``): the explicit step ``μ̃ ← μ̃ + δ (Dμ̃ − R ∂F/∂μ̃)`` moves mode
    ``λ`` by ``1 − δλ``. Entries autograd cannot give (a norm's second derivative at zero) count as 0. At most
    :data:`MAX_SUBSTEPS`, with a warning when the curvature asks for more.
    """
    inputs, _ = agent.sensors.read(obs)
    beliefs = leaves(agent.beliefs())
    wrt, structure = flatten_beliefs(beliefs)
    rates = [r for name, has_v in structure for r in ([1.0, agent.units[name].cause_rate] if has_v else [1.0])]
    with torch.enable_grad():
        grads = torch.autograd.grad(agent.free_energy(inputs, beliefs)[0].sum(), wrt, create_graph=True)
        hessian = per_agent_hessian(grads, wrt).detach()  # (B, N, N)
    hessian = _finite(hessian)
    root = torch.cat([torch.full((mu[0].numel(),), rate) for mu, rate in zip(wrt, rates, strict=True)]).sqrt().to(hessian)
    lam = float(torch.linalg.eigvalsh(root[:, None] * hessian * root).amax())
    substeps = max(1, math.ceil(dt * lam / STABLE_STEP))
    if substeps > MAX_SUBSTEPS:
        warnings.warn(
            f"integrator.substeps: the curvature asks for {substeps} Euler substeps (dt·λ_max {dt * lam:.1f}); "
            f"taking {MAX_SUBSTEPS}: set integrator.method=implicit for a model this stiff",
            stacklevel=2,
        )
    return min(substeps, MAX_SUBSTEPS)


def ie_proprio() -> ProprioSettings:
    """The IE arms' proprioception and reflex arc: weaker than a lone joint's (:class:`ProprioSettings`), since
    the extrinsic pathway also pulls the angles."""
    return ProprioSettings(pi=0.3, pi_vel=0.15, dt_action=1.7)


@dataclasses.dataclass
class IEArmSettings(Settings):
    """Everything :func:`build_ie_arm` needs besides the integrator and the batch.

    Attributes:
        body: the body (:class:`BodySettings`).
        targets: ``[{name, start, velocity, bounds, link}]``: objects to reach with link ``link`` (an index,
            ``-1`` = last, or a link name). ``start`` may hold one position per batch element.
        obstacles: ``[{name, start, velocity, bounds, radius}]``.
        proprio: the proprioceptive pathway and its reflex arc; actuator: what the commands drive (velocities
        or torques); ie: the IE link; vision: what is seen;
        attractor, posture, repulsion, joint_limits, obstacle_constraint, planner: the dynamics, priors and plan.
        reach_tolerance: distance that counts as reached (plant units).
    """

    body: BodySettings = dataclasses.field(default_factory=BodySettings)
    targets: list[dict] = dataclasses.field(default_factory=list)
    obstacles: list[dict] = dataclasses.field(default_factory=list)
    proprio: ProprioSettings = dataclasses.field(default_factory=ie_proprio)
    actuator: ActuatorSettings = dataclasses.field(default_factory=ActuatorSettings)
    ie: IELinkSettings = dataclasses.field(default_factory=IELinkSettings)
    vision: VisionSettings = dataclasses.field(default_factory=VisionSettings)
    attractor: AttractorSettings = dataclasses.field(default_factory=AttractorSettings)
    posture: PostureSettings = dataclasses.field(default_factory=PostureSettings)
    repulsion: RepulsionSettings = dataclasses.field(default_factory=RepulsionSettings)
    joint_limits: JointLimitSettings = dataclasses.field(default_factory=JointLimitSettings)
    obstacle_constraint: ObstacleConstraintSettings = dataclasses.field(default_factory=ObstacleConstraintSettings)
    planner: PlannerSettings = dataclasses.field(default_factory=PlannerSettings)
    reach_tolerance: float = 20.0

    def check(self) -> None:
        if self.planner.enabled and self.obstacles and len(self.targets) != 1:
            raise ConfigError(f"planner.enabled: plans a path to one target, got {len(self.targets)} targets")
        for kind, objects in (("targets", self.targets), ("obstacles", self.obstacles)):
            for i, spec in enumerate(objects):
                missing = {"name", "start"} - set(spec)
                if missing:
                    raise ConfigError(f"{kind}[{i}]: missing {sorted(missing)}")
        for i in range(len(self.targets)):
            self.target_link(i)

    def target_link(self, i: int) -> int:
        """Index of the link that reaches ``targets[i]``: its ``link`` entry, an index (``-1`` = last) or a link name."""
        body = self.body.spec()
        link = self.targets[i].get("link", -1)
        if isinstance(link, str):
            if link not in body.names:
                raise ConfigError(f"targets[{i}].link: no link named '{link}' (links: {', '.join(body.names)})")
            return body.names.index(link)
        if not isinstance(link, int) or not -len(body) <= link < len(body):
            raise ConfigError(f"targets[{i}].link: {link!r} is not a link of this {len(body)}-link body")
        return link % len(body)

    def target_links(self) -> list[int]:
        return [self.target_link(i) for i in range(len(self.targets))]

    def object_names(self) -> list[str]:
        return [t["name"] for t in self.targets] + [o["name"] for o in self.obstacles]

    def plans(self) -> bool:
        """Whether the agent plans a path of postures (:class:`PlannerSettings`)."""
        return self.planner.enabled and bool(self.obstacles)


class IEArm(NamedTuple):
    """What :func:`build_ie_arm` returns."""

    agent: Agent
    plant: ArmWorld
    target_links: list[int]  #: the link that reaches each target


def _extrinsic_dynamics(arm: IEArmSettings, ie: PlanarIE, target_links: list[int], scale: float, attract: bool) -> SumDynamics:
    """Attraction of the chosen links to the targets (unless not ``attract``), repulsion of every link from each obstacle."""
    parts = []
    if arm.targets and attract:
        parts.append(ExtrinsicAttractor(target_links, arm.attractor.gain, max_speed=arm.attractor.max_speed or None))
    for k, obstacle in enumerate(arm.obstacles):
        radius = (obstacle.get("radius", OBSTACLE_RADIUS) + arm.repulsion.margin) / scale
        parts.append(Repulsion([len(arm.targets) + k], radius, arm.repulsion.gain, ie.parent_index, base=ie.base[:2].tolist()))
    return SumDynamics(parts)


def _extrinsic_dynamics_precision(arm: IEArmSettings, links: int, attracted: list[int]) -> Precision:
    """``Πₓ`` per extrinsic entry: attracted positions, other positions, orientations."""
    pi = torch.full((1, 1, links, 4), arm.attractor.pi_free)  # (orders - 1, E, L, 4)
    pi[..., 2:] = arm.attractor.pi_orientation
    pi[0, 0, sorted({j for j in attracted if j >= 0}), :2] = arm.attractor.pi
    return Precision(pi, name="extrinsic/dynamics")


def _plan(arm: IEArmSettings, ie: PlanarIE, link: int, causes: torch.Tensor, seed: int) -> PosturePlan:
    """The path of postures of :class:`PlannerSettings`: from the initial angles to ``link`` on the target,
    around the obstacles, in model units; ``causes (B or 1, C, 2)`` are the initial beliefs about the
    target (first) and the obstacles. One scene for every agent gives one path ``(1, K + 1, L)``. Planned
    on a float64 copy of ``ie``; warns when the best path still touches an obstacle or misses the target
    by more than ``reach_tolerance``."""
    body, scale, batch, plan_cfg = arm.body.spec(), arm.body.unit_length(), causes.shape[0], arm.planner
    limits = torch.deg2rad(torch.tensor(body.limits_deg, dtype=torch.float64))
    radii = [o.get("radius", OBSTACLE_RADIUS) / scale for o in arm.obstacles]
    planner = PosturePlanner(
        copy.deepcopy(ie).double(),
        link,
        radii,
        plan_cfg.margin / scale,
        limits[:, 0],
        limits[:, 1],
        waypoints=plan_cfg.waypoints,
        samples=plan_cfg.samples,
        restarts=plan_cfg.restarts,
        iters=plan_cfg.iters,
        seed=seed,
    )
    causes = causes.detach().double()
    start = torch.deg2rad(torch.tensor(body.init_deg, dtype=torch.float64)).expand(batch, -1)
    plan = planner(start, causes[:, 0], causes[:, 1:])
    bad = (plan.clearance <= 0) | (plan.reach_error * scale > arm.reach_tolerance)
    if bool(bad.any()):
        warnings.warn(
            f"planner: {int(bad.sum())} of {batch} planned paths touch an obstacle or miss the target "
            f"(clearance {float(plan.clearance.min() * scale):.1f}, reach error {float(plan.reach_error.max() * scale):.1f}); "
            "try more planner.restarts or planner.iters",
            stacklevel=3,
        )
    return plan


def scene_specs(arm: IEArmSettings) -> list[ObjectSpec]:
    """Targets (balls) and obstacles (squares) of the plant."""
    specs = [
        ObjectSpec(t["name"], "ball", "linear", t["start"], t.get("velocity", [0.0, 0.0]), bounds=t.get("bounds"), size=10.0)
        for t in arm.targets
    ]
    for o in arm.obstacles:
        velocity, size = o.get("velocity", [0.0, 0.0]), o.get("radius", OBSTACLE_RADIUS)
        specs.append(ObjectSpec(o["name"], "square", "linear", o["start"], velocity, bounds=o.get("bounds"), size=size))
    return specs


def _object_starts(arm: IEArmSettings, scale: float) -> torch.Tensor | None:
    """``(B or 1, C, 2)`` initial cause beliefs: the objects' starts (model units), one per agent when
    every batch element has its own scene."""
    starts = [torch.as_tensor(o["start"], dtype=torch.get_default_dtype()).reshape(-1, 2) for o in arm.targets + arm.obstacles]
    if not starts:
        return None
    return torch.stack([s.expand(max(len(s) for s in starts), 2) for s in starts], dim=1) / scale


def _obstacle_constraint(arm: IEArmSettings, ie: PlanarIE, scale: float) -> dict:
    cfg = arm.obstacle_constraint
    if not arm.obstacles or cfg.pi <= 0:
        return {}
    radii = [(o.get("radius", OBSTACLE_RADIUS) + cfg.margin) / scale for o in arm.obstacles]
    depth = ObstacleDepth(range(len(arm.targets), len(arm.object_names())), radii, ie, sources=cfg.sources)
    pi = cfg.pi
    if cfg.orders == 2:  # (orders, sources, L, O): the motion term has its own precision
        pi = torch.tensor([cfg.pi, cfg.pi_vel or cfg.pi]).view(2, 1, 1, 1)
    return {"obstacles": Constraint(depth, Precision(pi, name="extrinsic/obstacles"), orders=cfg.orders)}


def _posture_intention(arm: IEArmSettings, ie: PlanarIE, body: BodySpec, target_links: list[int], starts, seed: int) -> dict:
    """The intrinsic unit's arguments for :class:`PostureSettings`: the potential posture ``θ*`` ``(1, L)`` as its
    hidden cause, starting at the bent posture (:func:`~pcaif.hierarchy.bent_posture`) or the best of
    ``samples`` postures for the initial targets ``starts`` ``(B or 1, C, 2)``
    (:func:`~pcaif.hierarchy.sampled_posture`), the reach and limit constraints on it, and the attractor of
    the angles toward it."""
    cfg, limits = arm.posture, torch.deg2rad(torch.tensor(body.limits_deg))
    init = torch.deg2rad(torch.tensor(body.init_deg))
    start = bent_posture(limits, init, body.parents)
    if cfg.samples > 0:
        generator = torch.Generator().manual_seed(seed)
        targets = starts[:, : len(target_links)]
        start = sampled_posture(ie, target_links, targets, limits, start[None], cfg.samples, generator, start=init)
    # two orders: the posture's path moves with the targets' believed velocity (PostureReach, orders 2)
    reach = PostureReach(ie, target_links, list(range(len(target_links))), orders=2)
    constraints = {"reach": Constraint(reach, Precision(cfg.pi, name="intrinsic/reach"))}
    if cfg.pi_limits > 0:
        wall = PostureLimits(limits[:, 0], limits[:, 1])
        constraints["posture_limits"] = Constraint(wall, Precision(cfg.pi_limits, name="intrinsic/posture_limits"))
    return {
        "cause_shape": (1, len(body)),
        "init_cause": start.unsqueeze(-2),  # (1, L) or (B, 1, L)
        "cause_orders": 2,
        "cause_rate": cfg.rate,
        "constraints": constraints,
        "dynamics": _posture_dynamics(arm, len(body)),
        "dynamics_precision": Precision(cfg.pi_dynamics, name="intrinsic/posture"),
    }


def _posture_dynamics(arm: IEArmSettings, links: int) -> nn.Module:
    """The angles' intention: :class:`PostureAttractor` for velocity joints (capped at ``max_speed``), its
    velocity tracked at ``λ = 4 ζ² k`` (:class:`TrackVelocity`, an acceleration prior) for torque joints,
    capped by braking only (:class:`PostureSettings`)."""
    cfg = arm.posture
    if arm.actuator.kind != "torque":
        return PostureAttractor(cfg.gain, cfg.max_speed or None)
    field = PostureAttractor(cfg.gain, None, _braking(arm, links))
    return TrackVelocity(field, 4 * cfg.damping_ratio**2 * cfg.gain)


def _braking(arm: IEArmSettings, links: int) -> torch.Tensor | None:
    """``braking · g · limit / I`` per torque-driven joint (:class:`PostureSettings`), ``None`` for velocity joints."""
    if arm.actuator.kind != "torque":
        return None
    constants = arm.actuator.constants(links)
    gear, inertia = torch.tensor(constants["gear"]), torch.tensor(constants["inertia"])
    return arm.posture.braking * gear * arm.actuator.bound() / inertia


def _joint_limit_prior(arm: IEArmSettings, body: BodySpec, prior: Prior | None) -> Prior | None:
    if arm.joint_limits.pi <= 0:
        return prior
    if prior is not None:
        raise ConfigError("joint_limits.pi: this agent already has a prior over the angles; joint limits cannot be added to it")
    limits = torch.deg2rad(torch.tensor(body.limits_deg))
    return Prior(Precision(arm.joint_limits.pi, name="intrinsic/limits"), mean=JointLimits(limits[:, 0], limits[:, 1]))


def build_ie_arm(
    arm: IEArmSettings,
    integrator: IntegratorSettings | None = None,
    *,
    batch_size: int = 1,
    seed: int = 0,
    device: str | torch.device = "cpu",
    intrinsic_prior: Prior | None = None,
    paths: Sequence[nn.Module] = (),
) -> IEArm:
    """The agent and plant of an IE arm, and the attracted link of each target.

    Args:
        arm: the body, its scene and its settings (validated here).
        integrator: ``dt``, ``substeps`` and ``method`` (default :func:`ie_integrator`). ``substeps`` 0 takes
            :func:`curvature_substeps` at the initial beliefs and the plant's first observation (Euler; one
            step for the implicit method); the agent's ``substeps`` holds the number taken.
        batch_size: independent agents; seed: of the posture planner's random starts.
        intrinsic_prior: a prior over the intrinsic unit's states (e.g. an :class:`OrientationHold`), or ``None``.
        paths: more extrinsic dynamics that act on one link each (``LineAttractor``, ``CircleAttractor``); the
            links they move get the attracted links' ``attractor.pi``.
    """
    integrator = ie_integrator() if integrator is None else integrator
    arm.validate()
    integrator.validate()
    body, scale, dt = arm.body.spec(), arm.body.unit_length(), integrator.dt
    intrinsic_prior = _joint_limit_prior(arm, body, intrinsic_prior)
    ie = PlanarIE(BodySpec([dataclasses.replace(link, length=link.length / scale) for link in body.links]))
    links, names, torque = len(body), arm.object_names(), arm.actuator.kind == "torque"
    target_links = arm.target_links() + [-1] * len(arm.obstacles)
    proprio, proprio_sensor, action_map = proprio_pathway(arm.proprio, dt, "intrinsic", links, arm.actuator)
    vision = Likelihood(lambda x, v: x[:, 0, :, :2], Precision(arm.vision.pi_links, name="extrinsic/vision"), linear=True)
    pi_objects = torch.tensor([arm.vision.pi_objects, arm.vision.pi_objects_vel]).view(2, 1, 1)
    objects = Likelihood(lambda x, v: v[:, 0], Precision(pi_objects, name="extrinsic/objects"), linear=True)
    starts = _object_starts(arm, scale)
    plan = _plan(arm, ie, target_links[0], starts, seed) if arm.plans() else None
    reach_posture = arm.posture.enabled and bool(arm.targets) and plan is None
    # a planned path or a potential posture moves the angles: the extrinsic attractor would pull the hand straight
    pull_hand = plan is None and not reach_posture
    dynamics = _extrinsic_dynamics(arm, ie, target_links, scale, attract=pull_hand)
    dynamics.parts.extend(paths)
    extrinsic = {"constraints": _obstacle_constraint(arm, ie, scale), "likelihoods": {"vision": vision}}
    if dynamics.parts or not reach_posture:  # with a potential posture and nothing else, the frames' motion is free
        attracted = (target_links if pull_hand else []) + [p.link for p in paths]
        extrinsic |= {"dynamics": dynamics, "dynamics_precision": _extrinsic_dynamics_precision(arm, links, attracted)}
    sensors = [proprio_sensor, Sensor("ends", "extrinsic", "vision", scale=1 / scale)]
    if names:  # hidden causes: the objects' positions, seen by vision
        starts = starts[0] if starts.shape[0] == 1 else starts
        extrinsic["likelihoods"]["objects"] = objects
        extrinsic |= {
            "cause_shape": (len(names), 2),
            "cause_orders": 2,
            "cause_rate": arm.vision.cause_rate,
            "init_cause": starts,
        }
        sensors.append(Sensor(names, "extrinsic", "objects", orders=2, dt=dt, scale=1 / scale, stack=True))
    follow = {}
    if plan is not None:
        follower = PosturePath(plan.waypoints, arm.planner.speed, arm.planner.gain)
        follow = {"dynamics": follower, "dynamics_precision": Precision(arm.planner.pi, name="intrinsic/plan")}
    elif reach_posture:
        follow = _posture_intention(arm, ie, body, target_links[: len(arm.targets)], _object_starts(arm, scale), seed)
    unit_i, unit_e = ie_units(
        ie,
        torch.deg2rad(torch.tensor(body.init_deg)).unsqueeze(0),  # (1, L)
        Precision(arm.ie.pi_extrinsic, name="extrinsic/ie"),
        # with nothing moving the frames, they follow the angles: a velocity link would drag the angles' motion
        link_orders=1 if reach_posture and "dynamics" not in extrinsic else arm.ie.link_orders,
        intrinsic={"likelihoods": {"proprio": proprio}, "prior_x": intrinsic_prior, "orders": 3 if torque else 2} | follow,
        extrinsic=extrinsic,
        batch_size=batch_size,
    )
    agent = Agent(
        [unit_i, unit_e],
        dt=dt,
        sensors=SensorMap(sensors),
        action_map=action_map,
        dt_action=arm.proprio.dt_action,
        substeps=max(1, integrator.substeps),
        integrator=integrator.make_integrator(),
    )
    world = {"objects": scene_specs(arm), "noise": proprio_noise(arm.proprio), "batch_size": batch_size, "device": device}
    if torque:
        constants = arm.actuator.constants(links)
        plant = TorqueArm.from_body(body, dt=dt, torque_limit=arm.actuator.bound(), **constants, **world)
    else:
        plant = ArmWorld.from_body(body, dt=dt, **world)
    if integrator.substeps == 0 and integrator.method == "euler":  # the implicit step is stable in one
        agent.substeps = curvature_substeps(agent, plant.reset(seed), dt)
    return IEArm(agent, plant, target_links)


def start_at(agent: Agent, angles: torch.Tensor) -> None:
    """Start an IE arm's beliefs at observed joint angles: the intrinsic unit's 0th order at ``angles``
    ``(B, L)`` (radians), its motion at rest, the extrinsic frames at their forward kinematics (consistent, so
    the IE link starts without error). The causes (targets, a potential posture) are kept.

    Raises:
        ValueError: ``angles`` is not a finite ``(B, L)`` tensor for this agent's batch and body; nothing is changed.
    """
    unit_i, unit_e = agent.units["intrinsic"], agent.units["extrinsic"]
    check_tensor("start_at: angles", angles, (agent.batch_size, unit_i.state_shape[-1]))
    mu_i = torch.zeros_like(unit_i.mu_x)
    mu_i[:, 0, 0] = angles.to(mu_i)
    mu_e = torch.zeros_like(unit_e.mu_x)
    mu_e[:, 0] = unit_e.prior_x.link.ie.chain_from_angles(mu_i[:, 0]).detach()
    agent.set_beliefs({"intrinsic": (mu_i, None), "extrinsic": (mu_e, None)})
