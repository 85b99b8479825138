"""The IE-arm agent shared by the Chapter 3 tasks: a body, targets to reach and obstacles to avoid.

Two units over the whole body (``pcaif.hierarchy``): intrinsic angles ``(1, L)`` with proprioception,
and extrinsic frames ``(1, L, 4)`` linked to them by ``eq:kin_lkh``. The extrinsic unit's hidden causes
are the positions of the targets and obstacles ``(C, 2)`` as paths ``[v, v']`` (seen by vision);
its dynamics pull chosen links to the targets and push every link out of the obstacles. Positions are
in model units (the plant's divided by the arm's reach), so precisions and gains are of order one.
"""

from __future__ import annotations

import copy
import dataclasses
import warnings
from collections.abc import Sequence

import torch
from torch import nn

from pcaif import Agent, ArmWorld, Constraint, Likelihood, ObjectSpec, Precision, Prior, Sensor, SensorMap
from pcaif.config import ConfigError
from pcaif.hierarchy import (
    ExtrinsicAttractor,
    JointLimits,
    ObstacleDepth,
    PlanarIE,
    PosturePath,
    PosturePlan,
    PosturePlanner,
    Repulsion,
    SumDynamics,
    ie_units,
)
from pcaif.kinematics import BodySpec, LinkSpec, chain, closest_points_on_segments
from pcaif.rollout import section

from ._common import ArmTaskConfig, Task, first_step_within, proprio_noise, proprio_pathway, save_figure, subplots

OBSTACLE_RADIUS = 30.0  #: an obstacle's radius (plant units) when its spec gives none


@dataclasses.dataclass
class IEArmConfig(ArmTaskConfig):
    """Attributes:
    lengths, init_deg, limits_deg: a serial chain (used when ``links`` is empty).
    links: a tree, as a list of ``{name, parent, length, init_deg, limits_deg}``.
    targets: ``[{name, start, velocity, link}]``: objects to reach with link ``link`` (-1 = last).
    obstacles: ``[{name, start, velocity, radius}]``.
    pi_extrinsic: ``Π_e`` of the IE link; pi_vision: of the observed link positions;
    pi_objects, pi_objects_vel: of the observed object positions and velocities;
    pi_dynamics: ``Πₓ`` of the extrinsic attractors on the attracted links' positions;
    pi_dynamics_free: ``Πₓ`` of the other links' positions, whose dynamics say "no motion" unless a
    repulsion acts: a small value lets the chain follow the hand;
    pi_dynamics_orientation: ``Πₓ`` of every link's orientation (no motion unless attracted): it damps
    the otherwise free orientation entries of the extrinsic frames;
    attractor_gain, attractor_max_speed, repulsion_gain, repulsion_margin:
    the attractors (a max speed of 0 leaves the pull linear; the margin is added to an obstacle's radius).
    link_orders: 2 links the extrinsic velocities to the intrinsic ones too (``IELink``); 1 is the paper's.
    pi_limits: precision of a prior that keeps the believed angles inside the body's ``limits_deg``
    (:class:`~pcaif.hierarchy.JointLimits`); 0 leaves them unconstrained.
    pi_obstacles: precision of a :class:`~pcaif.Constraint` that no link lies within ``obstacle_margin``
    of an obstacle (:class:`~pcaif.hierarchy.ObstacleDepth`, measured on ``obstacle_sources``: the
    extrinsic ``frames`` and/or the forward kinematics of the ``angles``); 0 (default) leaves it out, so
    that only the repulsion acts. obstacle_orders: 2 also constrains the motion (the depth's rate of
    change), with precision ``pi_obstacles_vel`` (0: ``pi_obstacles``).
    plan_path: plan a path of postures around the obstacles before moving (:class:`~pcaif.hierarchy.PosturePlanner`,
    once, from the initial beliefs about the target and the obstacles, so neither a moving target nor a
    moving obstacle is followed; one target) and follow it with the
    intrinsic unit's dynamics (:class:`~pcaif.hierarchy.PosturePath`, precision ``pi_plan``, speed
    ``plan_speed`` radians per unit time, gain ``plan_gain``) instead of the extrinsic attractor. The plan
    penalises passes narrower than ``plan_margin`` (plant units) from the obstacles' edges; plan_waypoints, plan_samples,
    plan_restarts, plan_iters: its steps, the postures checked per step, its starting paths and Adam steps.
    length_unit: plant units per model unit (0: the mean link length). Every extrinsic quantity is
    divided by it, so that a link's length in model units is about 1 and the IE gradient on an angle
    (``∝ l ε``) is as strong as the one on a position (``∝ ε``); with the total length as the unit the
    angles barely feel the extrinsic errors and the reach is slow.
    reach_tolerance: distance that counts as reached (plant units).

    """

    lengths: list[float] = dataclasses.field(default_factory=lambda: [100.0, 140.0, 180.0, 80.0])
    init_deg: list[float] = dataclasses.field(default_factory=lambda: [30.0, 30.0, 30.0, 30.0])
    limits_deg: list[list[float]] = dataclasses.field(default_factory=list)
    links: list[dict] = dataclasses.field(default_factory=list)
    targets: list[dict] = dataclasses.field(default_factory=list)
    obstacles: list[dict] = dataclasses.field(default_factory=list)
    pi_proprio: float = 0.3
    pi_proprio_vel: float = 0.15
    dt_action: float = 1.7
    pi_extrinsic: float = 0.75
    pi_vision: float = 0.4
    pi_objects: float = 4.0
    pi_objects_vel: float = 1.0
    pi_dynamics: float = 1.6
    pi_dynamics_free: float = 0.1
    pi_dynamics_orientation: float = 0.2
    attractor_gain: float = 0.35
    attractor_max_speed: float = 0.0
    repulsion_gain: float = 1.0
    repulsion_margin: float = 20.0
    cause_rate: float = 1.0
    link_orders: int = 2
    pi_limits: float = 0.0
    pi_obstacles: float = 0.0
    obstacle_margin: float = 40.0
    obstacle_sources: list[str] = dataclasses.field(default_factory=lambda: ["frames", "angles"])
    obstacle_orders: int = 2
    pi_obstacles_vel: float = 0.0
    plan_path: bool = False
    plan_margin: float = 30.0
    plan_speed: float = 0.1
    plan_gain: float = 1.0
    pi_plan: float = 1.0
    plan_waypoints: int = 40
    plan_samples: int = 6
    plan_restarts: int = 12
    plan_iters: int = 300
    length_unit: float = 0.0
    reach_tolerance: float = 20.0

    def validate(self) -> None:
        super().validate()
        if self.length_unit < 0:
            raise ConfigError(f"length_unit must be >= 0 (0: the mean link length), got {self.length_unit}")
        if self.pi_limits < 0:
            raise ConfigError(f"pi_limits must be >= 0 (0: no joint-limit prior), got {self.pi_limits}")
        for key in ("pi_obstacles", "pi_obstacles_vel", "obstacle_margin"):
            if getattr(self, key) < 0:
                raise ConfigError(f"{key} must be >= 0, got {getattr(self, key)}")
        if self.obstacle_orders not in (1, 2):
            raise ConfigError(f"obstacle_orders must be 1 or 2, got {self.obstacle_orders}")
        unknown = set(self.obstacle_sources) - set(ObstacleDepth.SOURCES)
        if unknown or not self.obstacle_sources:
            raise ConfigError(f"obstacle_sources must be some of {list(ObstacleDepth.SOURCES)}, got {self.obstacle_sources}")
        if self.plan_path and self.obstacles and len(self.targets) != 1:
            raise ConfigError(f"plan_path: plans a path to one target, got {len(self.targets)} targets")
        for key in ("plan_waypoints", "plan_samples", "plan_restarts", "plan_iters"):
            if not isinstance(getattr(self, key), int) or getattr(self, key) < 1:
                raise ConfigError(f"{key} must be an integer >= 1, got {getattr(self, key)!r}")
        if self.plan_margin < 0:
            raise ConfigError(f"plan_margin must be >= 0, got {self.plan_margin}")
        self.require_positive("plan_speed", "plan_gain", "pi_plan")
        self.require_positive(
            "pi_extrinsic",
            "pi_vision",
            "pi_objects",
            "pi_objects_vel",
            "pi_dynamics",
            "pi_dynamics_free",
            "pi_dynamics_orientation",
            "cause_rate",
        )
        self.body()  # raises on a bad spec
        for i, target in enumerate(self.targets):
            missing = {"name", "start"} - set(target)
            if missing:
                raise ConfigError(f"targets[{i}]: missing {sorted(missing)}")
            self.target_link(i)
        for i, obstacle in enumerate(self.obstacles):
            missing = {"name", "start"} - set(obstacle)
            if missing:
                raise ConfigError(f"obstacles[{i}]: missing {sorted(missing)}")

    def target_link(self, i: int) -> int:
        """Index of the link that reaches ``targets[i]``: its ``link`` entry, an index (``-1`` = last) or a link name."""
        body = self.body()
        link = self.targets[i].get("link", -1)
        if isinstance(link, str):
            if link not in body.names:
                raise ConfigError(f"targets[{i}].link: no link named '{link}' (links: {', '.join(body.names)})")
            return body.names.index(link)
        if not isinstance(link, int) or not -len(body) <= link < len(body):
            raise ConfigError(f"targets[{i}].link: {link!r} is not a link of this {len(body)}-link body")
        return link % len(body)

    def unit_length(self) -> float:
        """Plant units per model unit."""
        return self.length_unit if self.length_unit > 0 else float(sum(self.body().lengths)) / len(self.body())

    def body(self) -> BodySpec:
        if self.links:
            return BodySpec([LinkSpec(**link) for link in self.links])
        return chain(self.lengths, self.init_deg, self.limits_deg or None)


def extrinsic_dynamics(
    cfg: IEArmConfig, ie: PlanarIE, target_links: list[int], scale: float, attract: bool = True
) -> SumDynamics:
    """Attraction of the chosen links to the targets (unless not ``attract``), repulsion of every link from each obstacle."""
    parts = []
    if cfg.targets and attract:
        parts.append(ExtrinsicAttractor(target_links, cfg.attractor_gain, max_speed=cfg.attractor_max_speed or None))
    for k, obstacle in enumerate(cfg.obstacles):
        radius = (obstacle.get("radius", OBSTACLE_RADIUS) + cfg.repulsion_margin) / scale
        parts.append(Repulsion([len(cfg.targets) + k], radius, cfg.repulsion_gain, ie.parent_index, base=ie.base[:2].tolist()))
    return SumDynamics(parts)


def extrinsic_dynamics_precision(cfg: IEArmConfig, links: int, target_links: list[int]) -> Precision:
    """``Πₓ`` per extrinsic entry: attracted positions, other positions, orientations."""
    pi = torch.full((1, 1, links, 4), cfg.pi_dynamics_free)  # (orders - 1, E, L, 4)
    pi[..., 2:] = cfg.pi_dynamics_orientation
    pi[0, 0, sorted({j for j in target_links if j >= 0}), :2] = cfg.pi_dynamics
    return Precision(pi, name="extrinsic/dynamics")


def plan_posture_path(cfg: IEArmConfig, ie: PlanarIE, link: int, causes: torch.Tensor) -> PosturePlan:
    """The path of postures of ``cfg.plan_path``: from the initial angles to ``link`` on the target, around
    the obstacles, all in model units; ``causes (B or 1, C, 2)`` are the initial beliefs about the target
    (first) and the obstacles (after it). One scene for every agent gives one path ``(1, K + 1, L)``.
    Planned on a float64 copy of ``ie``; warns when the best path still touches an obstacle or misses the
    target by more than ``reach_tolerance``."""
    body, scale, batch = cfg.body(), cfg.unit_length(), causes.shape[0]
    limits = torch.deg2rad(torch.tensor(body.limits_deg, dtype=torch.float64))
    radii = [o.get("radius", OBSTACLE_RADIUS) / scale for o in cfg.obstacles]
    planner = PosturePlanner(
        copy.deepcopy(ie).double(),
        link,
        radii,
        cfg.plan_margin / scale,
        limits[:, 0],
        limits[:, 1],
        waypoints=cfg.plan_waypoints,
        samples=cfg.plan_samples,
        restarts=cfg.plan_restarts,
        iters=cfg.plan_iters,
        seed=cfg.seed,
    )
    causes = causes.detach().double()
    start = torch.deg2rad(torch.tensor(body.init_deg, dtype=torch.float64)).expand(batch, -1)
    plan = planner(start, causes[:, 0], causes[:, 1:])
    bad = (plan.clearance <= 0) | (plan.reach_error * scale > cfg.reach_tolerance)
    if bool(bad.any()):
        warnings.warn(
            f"plan_path: {int(bad.sum())} of {batch} planned paths touch an obstacle or miss the target "
            f"(clearance {float(plan.clearance.min() * scale):.1f}, reach error {float(plan.reach_error.max() * scale):.1f}); "
            "try more plan_restarts or plan_iters",
            stacklevel=2,
        )
    return plan


def scene_specs(cfg: IEArmConfig) -> list[ObjectSpec]:
    """Targets (balls) and obstacles (squares) of the plant."""
    specs = [
        ObjectSpec(t["name"], "ball", "linear", t["start"], t.get("velocity", [0.0, 0.0]), bounds=t.get("bounds"), size=10.0)
        for t in cfg.targets
    ]
    for o in cfg.obstacles:
        velocity, size = o.get("velocity", [0.0, 0.0]), o.get("radius", OBSTACLE_RADIUS)
        specs.append(ObjectSpec(o["name"], "square", "linear", o["start"], velocity, bounds=o.get("bounds"), size=size))
    return specs


def build_ie_arm(cfg: IEArmConfig, intrinsic_prior: Prior | None = None, paths: Sequence[nn.Module] = ()):
    """Agent, plant and the attracted link of each target, for an IE-arm task.

    Args:
        intrinsic_prior: a prior over the intrinsic unit's states (e.g. an :class:`OrientationHold`), or ``None``.
        paths: more extrinsic dynamics that act on one link each (``LineAttractor``, ``CircleAttractor``); the
            links they move get the attracted links' ``pi_dynamics``.
    """
    body = cfg.body()
    scale = cfg.unit_length()
    if cfg.pi_limits > 0:
        if intrinsic_prior is not None:
            raise ConfigError("pi_limits: this task already has a prior over the angles; joint limits cannot be added to it")
        limits = torch.deg2rad(torch.tensor(body.limits_deg))
        intrinsic_prior = Prior(Precision(cfg.pi_limits, name="intrinsic/limits"), mean=JointLimits(limits[:, 0], limits[:, 1]))
    ie = PlanarIE(BodySpec([dataclasses.replace(link, length=link.length / scale) for link in body.links]))
    links = len(body)
    names = [t["name"] for t in cfg.targets] + [o["name"] for o in cfg.obstacles]
    target_links = [cfg.target_link(i) for i in range(len(cfg.targets))] + [-1] * len(cfg.obstacles)
    proprio, proprio_sensor, action_map = proprio_pathway(cfg, "intrinsic", links)
    vision = Likelihood(lambda x, v: x[:, 0, :, :2], Precision(cfg.pi_vision, name="extrinsic/vision"), linear=True)
    pi_objects = torch.tensor([cfg.pi_objects, cfg.pi_objects_vel]).view(2, 1, 1)
    objects = Likelihood(lambda x, v: v[:, 0], Precision(pi_objects, name="extrinsic/objects"), linear=True)
    # initial cause beliefs: the objects' starts, one per agent when every batch element has its own scene
    starts = [torch.as_tensor(o["start"], dtype=torch.get_default_dtype()).reshape(-1, 2) for o in cfg.targets + cfg.obstacles]
    starts = (
        torch.stack([s.expand(max(len(s) for s in starts), 2) for s in starts], dim=1) / scale if starts else None
    )  # (B or 1, C, 2)
    plan = None
    if cfg.plan_path and cfg.obstacles:
        plan = plan_posture_path(cfg, ie, target_links[0], starts)
    # a planned path moves the angles: the extrinsic attractor would pull the hand straight at the target
    dynamics = extrinsic_dynamics(cfg, ie, target_links, scale, attract=plan is None)
    dynamics.parts.extend(paths)
    constraints = {}
    if cfg.obstacles and cfg.pi_obstacles > 0:
        radii = [(o.get("radius", OBSTACLE_RADIUS) + cfg.obstacle_margin) / scale for o in cfg.obstacles]
        depth = ObstacleDepth(range(len(cfg.targets), len(names)), radii, ie, sources=cfg.obstacle_sources)
        pi = cfg.pi_obstacles
        if cfg.obstacle_orders == 2:  # (orders, sources, L, O): the motion term has its own precision
            pi = torch.tensor([cfg.pi_obstacles, cfg.pi_obstacles_vel or cfg.pi_obstacles]).view(2, 1, 1, 1)
        constraints["obstacles"] = Constraint(depth, Precision(pi, name="extrinsic/obstacles"), orders=cfg.obstacle_orders)
    extrinsic = {
        "constraints": constraints,
        "likelihoods": {"vision": vision},
        "dynamics": dynamics,
        "dynamics_precision": extrinsic_dynamics_precision(
            cfg, links, (target_links if plan is None else []) + [p.link for p in paths]
        ),
    }
    sensors = [proprio_sensor, Sensor("ends", "extrinsic", "vision", scale=1 / scale)]
    if names:  # hidden causes: the objects' positions, seen by vision
        starts = starts[0] if starts.shape[0] == 1 else starts
        extrinsic["likelihoods"]["objects"] = objects
        extrinsic |= {"cause_shape": (len(names), 2), "cause_orders": 2, "cause_rate": cfg.cause_rate, "init_cause": starts}
        sensors.append(Sensor(names, "extrinsic", "objects", orders=2, dt=cfg.dt, scale=1 / scale, stack=True))
    follow = {}
    if plan is not None:
        follower = PosturePath(plan.waypoints, cfg.plan_speed, cfg.plan_gain)
        follow = {"dynamics": follower, "dynamics_precision": Precision(cfg.pi_plan, name="intrinsic/plan")}
    unit_i, unit_e = ie_units(
        ie,
        torch.deg2rad(torch.tensor(body.init_deg)).unsqueeze(0),  # (1, L)
        Precision(cfg.pi_extrinsic, name="extrinsic/ie"),
        link_orders=cfg.link_orders,
        intrinsic={"likelihoods": {"proprio": proprio}, "prior_x": intrinsic_prior} | follow,
        extrinsic=extrinsic,
        batch_size=cfg.batch_size,
    )
    agent = Agent(
        [unit_i, unit_e],
        dt=cfg.dt,
        sensors=SensorMap(sensors),
        action_map=action_map,
        dt_action=cfg.dt_action,
        substeps=cfg.substeps,  # the stiff settings of some tasks need them however the agent is built
    )
    plant = ArmWorld.from_body(
        body, dt=cfg.dt, objects=scene_specs(cfg), noise=proprio_noise(cfg), batch_size=cfg.batch_size, device=cfg.device
    )
    return agent, plant, target_links


def segment_clearance(joints_start: torch.Tensor, joints_end: torch.Tensor, point: torch.Tensor) -> torch.Tensor:
    """Distance from ``point (..., 2)`` to each segment ``[start, end] (..., L, 2)``: ``(..., L)``."""
    _, closest = closest_points_on_segments(joints_start, joints_end, point.unsqueeze(-2))
    return (point.unsqueeze(-2) - closest).norm(dim=-1)


def reach_metrics(cfg: IEArmConfig, data: dict, target_links: list[int]) -> dict:
    """Distances of the chosen links to their targets, reaching steps and clearance from obstacles."""
    info = section(data, "info")
    ends = info["ends"]  # (T, B, L, 2)
    out = {}
    errors = []
    for c, t in enumerate(cfg.targets):
        errors.append((ends[:, :, target_links[c]] - info[t["name"]]).norm(dim=-1))  # (T, B)
    if errors:
        err = torch.stack(errors, -1)  # (T, B, targets)
        worst = err.max(-1).values
        first = first_step_within(worst, cfg.reach_tolerance)
        out["final_error"] = float(err[-1].max(-1).values.mean())
        out["final_errors"] = [float(e) for e in err[-1].mean(0)]
        out["steps_to_reach"] = int(first.max()) if (first >= 0).all() else -1
        out["reached_fraction"] = float((first >= 0).float().mean())
    if cfg.obstacles:
        out["min_clearance"] = float(obstacle_clearance(cfg, data).min())
    return out


def obstacle_clearance(cfg: IEArmConfig, data: dict) -> torch.Tensor:
    """``(B,)`` smallest distance over the run between the real body's segments and any obstacle's edge."""
    parents = torch.tensor(cfg.body().parents) + 1
    ends, joints = data["info/ends"], data["info/joints"]  # (T, B, L, 2), (T, B, L + 1, 2)
    starts = joints.index_select(2, parents)
    clear = []
    for o in cfg.obstacles:
        edge = segment_clearance(starts, ends, data[f"info/{o['name']}"]) - o.get("radius", OBSTACLE_RADIUS)  # (T, B, L)
        clear.append(edge.min(-1).values.min(0).values)
    return torch.stack(clear).min(0).values


def draw_ie_scene(cfg: IEArmConfig, data: dict, t: int) -> dict:
    """Real body (segments by parent), believed body, targets and obstacles at step ``t``."""
    parents = torch.tensor(cfg.body().parents) + 1
    joints = data["info/joints"][t, 0]
    belief = torch.cat([torch.zeros(1, 2), data["mu_x/extrinsic"][t, 0, 0, 0, :, :2] * cfg.unit_length()])
    arms = [(torch.stack([joints[p], joints[j + 1]]), {"color": "tab:blue", "lw": 2}) for j, p in enumerate(parents.tolist())]
    arms += [
        (torch.stack([belief[p], belief[j + 1]]), {"color": "tab:cyan", "linestyle": "--", "lw": 0.8})
        for j, p in enumerate(parents.tolist())
    ]
    objects = [(data[f"info/{o['name']}"][t, 0], "ball", 10.0, "tab:red") for o in cfg.targets]
    objects += [(data[f"info/{o['name']}"][t, 0], "square", o.get("radius", OBSTACLE_RADIUS), "tab:green") for o in cfg.obstacles]
    return {"arms": arms, "objects": objects, "text": f"t={t}"}


class IEArmTask(Task):
    """A task with an IE-arm agent: builds it from :meth:`arm_config` (the task's config by default),
    draws its scene, and sizes the drawing to the body's reach."""

    def arm_config(self) -> IEArmConfig:
        """The config the agent and plant are built from (a task may add its scene to ``self.cfg``)."""
        return self.cfg

    @property
    def extent(self) -> float:
        body = self.cfg.body()  # the longest path from the base to a link's end
        return 1.05 * float((body.ancestors.double() @ torch.tensor(body.lengths, dtype=torch.float64)).max())

    def model_parts(self, cfg: IEArmConfig) -> dict:
        """Extra pieces of the agent's model, as keyword arguments of :func:`build_ie_arm` (default none)."""
        return {}

    def build(self):
        self.arm_cfg = self.arm_config()
        agent, plant, self.target_links = build_ie_arm(self.arm_cfg, **self.model_parts(self.arm_cfg))
        return agent, plant

    def scene(self, data, t):
        return draw_ie_scene(self.arm_cfg, data, t)


class ReachTargetsTask(IEArmTask):
    """An IE-arm task whose goal is to bring chosen links to targets (while avoiding obstacles):
    per-step link–target distances, :func:`reach_metrics`, and a plot of the distances and energies."""

    def distances(self, ends: torch.Tensor, info: dict) -> dict[str, torch.Tensor]:
        """``{"dist_<target>": |link − target|}`` for ``ends (…, L, 2)`` and the plant's object positions."""
        return {
            f"dist_{t['name']}": (ends[..., self.target_links[c], :] - info[t["name"]]).norm(dim=-1)
            for c, t in enumerate(self.arm_cfg.targets)
        }

    def step_metrics(self, t, out, obs, info):
        return self.distances(info["ends"], info)

    def metrics(self, data):
        return reach_metrics(self.arm_cfg, data, self.target_links)

    def plot(self, data, out_dir):
        info = section(data, "info")
        fig, ax = subplots(2, figsize=(7, 5))
        for key, dist in self.distances(info["ends"], info).items():
            ax[0].plot(dist[:, 0], label=key.removeprefix("dist_"))
        ax[0].axhline(self.arm_cfg.reach_tolerance, color="k", lw=0.6, ls=":")
        ax[0].set_ylabel("|link − target|")
        ax[0].set_yscale("log")
        ax[1].plot(data["term/extrinsic/prior_x"][:, 0], label="E extrinsic (IE link)")
        ax[1].plot(data["term/extrinsic/dynamics"][:, 0], label="E extrinsic dynamics")
        ax[1].set_xlabel("step")
        for a in ax:
            a.legend(fontsize=7)
        return [save_figure(fig, out_dir, f"{self.name}.png")]
