"""Tiny agents and their plants for the core tests, built from the library (no task, no config).

* :func:`joint`: one joint (``Unit`` of one angle, ``Attractor``, proprioceptive ``Likelihood`` and
  ``LinearActionMap``, an ``ArmWorld`` of one link) that reaches a fixed angle, or, with ``track``,
  follows a rotating target seen as a hidden cause path ``[v, v']`` through a ``Sensor``.
* :func:`path_joint`: the joint as one entity ``(1, 1)`` whose dynamics follow a hand-written path of
  postures (``pcaif.hierarchy.PosturePath``: argmin, searchsorted, gather).
* :func:`affordance`: two joints over two entities (self, ball); an ``Intentions`` dynamics copies the
  ball's configuration into the self's, gated by causes whose ``Prior`` a second unit (touch) sets;
  vision is a nonlinear likelihood (forward kinematics of every entity).
* :func:`ie_pair`: an intrinsic–extrinsic pair (``pcaif.hierarchy.ie_units``) over
  ``PlanarIE(chain([1, 1, 0.5]))``, linked at two orders (its motion by ``torch.func.jvp``), whose hand
  an ``ExtrinsicAttractor`` pulls to a moving ball held as a hidden cause path seen through a
  ``Sensor``; optionally with learnable lengths or another body (a tree).
* :func:`planned_arm`: ``pcaif.bodies.build_ie_arm`` of a 3-link arm with a target and an obstacle and
  a cheap posture plan (``PosturePath``, ``Repulsion``).

Each returns ``(agent, plant)``; modules are built in the default dtype (float64 under ``default_dtype``).
"""

from __future__ import annotations

import math
import warnings

import torch
from torch import nn

from pcaif import (
    Agent,
    ArmWorld,
    Attractor,
    Intentions,
    Likelihood,
    ObjectSpec,
    Precision,
    Prior,
    Sensor,
    SensorMap,
    Unit,
    planar_forward_kinematics,
)
from pcaif.bodies import BodySettings, IEArmSettings, PlannerSettings, ProprioSettings, build_ie_arm, proprio_pathway
from pcaif.core.settings import IntegratorSettings
from pcaif.hierarchy import ExtrinsicAttractor, PlanarIE, PosturePath, ie_units
from pcaif.kinematics import BodySpec, chain

DT = 0.3
LINK = 100.0  #: the joint's link (plant units; the joint agent's beliefs are angles)


def joint(batch_size: int = 1, *, track: bool = False, noise_deg: float = 0.0, substeps: int = 1):
    """One joint that reaches 120° from a belief at −40° (the arm at 0°), or with ``track`` follows a
    target from 60° at 0.8° a step, held as a cause path ``[v, v']``."""
    proprio, sensor, action_map = proprio_pathway(ProprioSettings(noise_deg=noise_deg), DT, "arm", 1)
    noise = {"joint_angles": math.radians(noise_deg)} if noise_deg > 0 else {}
    if not track:
        unit = Unit(
            "arm",
            (1,),
            init_state=math.radians(-40.0),
            dynamics=Attractor(target=math.radians(120.0)),
            dynamics_precision=Precision(2.0, name="arm/dynamics"),
            likelihoods={"proprio": proprio},
            batch_size=batch_size,
        )
        sensors, objects = [sensor], []
    else:
        target = Likelihood(lambda x, v: v[:, 0], Precision(torch.tensor([[2.0], [1.0]]), name="arm/target"), linear=True)
        unit = Unit(
            "arm",
            (1,),
            dynamics=Attractor(gain=1.0),
            dynamics_precision=Precision(1.0, name="arm/dynamics"),
            likelihoods={"proprio": proprio, "target": target},
            cause_shape=(1,),
            cause_orders=2,
            batch_size=batch_size,
        )
        sensors = [sensor, Sensor("target_angle", "arm", "target", orders=2, dt=DT)]
        objects = [ObjectSpec("target", motion="rotating", radius=LINK, phase_deg=60.0, angular_speed_deg=0.8)]
    agent = Agent([unit], dt=DT, sensors=SensorMap(sensors), action_map=action_map, dt_action=2.0, substeps=substeps)
    plant = ArmWorld([LINK], [0.0], dt=DT, objects=objects, noise=noise, batch_size=batch_size)
    return agent, plant


def path_joint(batch_size: int = 1, *, waypoints_deg=(-40.0, 0.0, 50.0, 90.0, 120.0)):
    """One joint, held as one entity ``(1, 1)``, whose belief follows the path of postures ``waypoints_deg``
    from −40° (the arm at 0°)."""
    proprio, sensor, action_map = proprio_pathway(ProprioSettings(), DT, "arm", 1)
    waypoints = torch.deg2rad(torch.tensor(waypoints_deg)).unsqueeze(-1)  # (K + 1, 1)
    unit = Unit(
        "arm",
        (1, 1),
        init_state=math.radians(-40.0),
        dynamics=PosturePath(waypoints, speed=0.4),
        dynamics_precision=Precision(2.0, name="arm/path"),
        likelihoods={"proprio": proprio},
        batch_size=batch_size,
    )
    agent = Agent([unit], dt=DT, sensors=SensorMap([sensor]), action_map=action_map, dt_action=2.0)
    return agent, ArmWorld([LINK], [0.0], dt=DT, batch_size=batch_size)


class HandPositions(nn.Module):
    """The hand position of every entity's configuration ``(B, N, J)`` → ``(B, N, 2)``, in units of the reach."""

    def __init__(self, lengths: list[float]):
        super().__init__()
        self.register_buffer("lengths", torch.tensor(lengths))

    def forward(self, x: torch.Tensor, v=None) -> torch.Tensor:
        return planar_forward_kinematics(x, self.lengths)[..., -1, :] / self.lengths.sum()


def affordance(batch_size: int = 1, *, noise_deg: float = 0.0, jitter: float = 0.0):
    """Two joints over entities (self, ball): the intention ``i(x) = W x`` copies the ball's configuration
    into the self's, with gain ``v``; the causes' prior ``η_v = 1 − σ(10 (μ_t − 0.5))`` comes from the
    touch unit's belief (top-down only); the hand and the ball are seen through forward kinematics."""
    lengths, joints = [60.0, 40.0], 2
    proprio, proprio_sensor, action_map = proprio_pathway(ProprioSettings(noise_deg=noise_deg), DT, "arm", joints)
    weights = torch.zeros(1, 2 * joints, 2 * joints)
    weights[0, :joints, joints:] = weights[0, joints:, joints:] = torch.eye(joints)  # self ← ball, ball stays

    def cause_prior(beliefs):
        return 1 - torch.sigmoid(10.0 * (beliefs["touch"][0][:, 0].detach() - 0.5))  # (B, 1)

    arm = Unit(
        "arm",
        (2, joints),
        init_state=torch.deg2rad(torch.tensor([30.0, 30.0])).expand(2, joints),
        dynamics=Intentions(weights, torch.zeros(1, 2 * joints)),
        dynamics_precision=Precision(0.5, name="arm/dynamics"),
        likelihoods={"proprio": proprio, "vision": Likelihood(HandPositions(lengths), Precision(4.0, name="arm/vision"))},
        cause_shape=(1,),
        init_cause=1.0,
        prior_v=Prior(Precision(4.0, name="arm/prior_v"), mean=cause_prior),
        cause_rate=0.3,
        batch_size=batch_size,
    )
    touch = Unit(
        "touch",
        (1,),
        dynamics=Attractor(target=0.0, gain=0.5),
        dynamics_precision=Precision(0.25, name="touch/dynamics"),
        likelihoods={"touch": Likelihood(lambda x, v: x, Precision(1.0, name="touch/touch"), linear=True)},
        batch_size=batch_size,
    )
    sensors = [proprio_sensor, Sensor(["hand", "ball"], "arm", "vision", scale=1 / sum(lengths), stack=True)]
    sensors.append(Sensor("touch_ball", "touch", "touch"))
    agent = Agent([arm, touch], dt=DT, sensors=SensorMap(sensors), action_map=action_map, dt_action=2.0)
    ball = ObjectSpec("ball", "ball", "linear", [70.0, 40.0], [-0.3, 0.5], jitter)
    noise = {"joint_angles": math.radians(noise_deg)} if noise_deg > 0 else {}
    plant = ArmWorld(lengths, [30.0, 30.0], dt=DT, objects=[ball], touch_radius=15.0, noise=noise, batch_size=batch_size)
    return agent, plant


def _positions(x: torch.Tensor, v=None) -> torch.Tensor:
    return x[:, 0, :, :2]  # the self's link ends (B, L, 2)


def _objects(x: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    return v[:, 0]  # the cause path (B, Kv, C, 2)


def ie_pair(
    batch_size: int = 1,
    *,
    body: BodySpec | None = None,
    targets: dict[str, tuple[int, list]] | None = None,
    noise_deg: float = 0.0,
    jitter: float = 0.0,
    substeps: int = 1,
    learnable_length: bool = False,
    pi_extrinsic: float = 0.75,
):
    """Intrinsic angles ``(1, L)`` and extrinsic frames ``(1, L, 4)`` linked at two orders, in model units
    (the plant's too). ``targets`` maps an object's name to ``(link, start)`` (default: the hand to a ball
    moving from ``[1.2, 1.5]``); a start may be one ``[x, y]`` per batch element (one cause each)."""
    body = chain([1.0, 1.0, 0.5], [60.0, 30.0, 20.0]) if body is None else body
    targets = {"ball": (-1, [1.2, 1.5])} if targets is None else targets
    links, names = len(body), list(targets)
    ie = PlanarIE(body, learnable_lengths=learnable_length)
    proprio, proprio_sensor, action_map = proprio_pathway(
        ProprioSettings(pi=0.3, pi_vel=0.15, dt_action=1.7, noise_deg=noise_deg), DT, "intrinsic", links
    )
    attracted = [link % links for link, _ in targets.values()]
    pi_dynamics = torch.full((1, 1, links, 4), 0.1)  # free positions
    pi_dynamics[..., 2:] = 0.2  # orientations
    pi_dynamics[0, 0, attracted, :2] = 1.6
    starts = [torch.as_tensor(start, dtype=torch.get_default_dtype()).reshape(-1, 2) for _, start in targets.values()]
    init_cause = torch.stack([s.expand(max(len(s) for s in starts), 2) for s in starts], dim=1)  # (B or 1, C, 2)
    objects = Likelihood(_objects, Precision(torch.tensor([4.0, 1.0]).view(2, 1, 1), name="extrinsic/objects"), linear=True)
    unit_i, unit_e = ie_units(
        ie,
        torch.deg2rad(torch.tensor(body.init_deg)).unsqueeze(0),
        Precision(pi_extrinsic, name="extrinsic/ie"),
        link_orders=2,
        intrinsic={"likelihoods": {"proprio": proprio}},
        extrinsic={
            "likelihoods": {
                "vision": Likelihood(_positions, Precision(0.4, name="extrinsic/vision"), linear=True),
                "objects": objects,
            },
            "dynamics": ExtrinsicAttractor(attracted, gain=0.35),
            "dynamics_precision": Precision(pi_dynamics, name="extrinsic/dynamics"),
            "cause_shape": (len(names), 2),
            "cause_orders": 2,
            "init_cause": init_cause[0] if init_cause.shape[0] == 1 else init_cause,
        },
        batch_size=batch_size,
    )
    sensors = [
        proprio_sensor,
        Sensor("ends", "extrinsic", "vision"),
        Sensor(names, "extrinsic", "objects", orders=2, dt=DT, stack=True),
    ]
    agent = Agent([unit_i, unit_e], dt=DT, sensors=SensorMap(sensors), action_map=action_map, dt_action=1.7, substeps=substeps)
    scene = [ObjectSpec(name, "ball", "linear", start, [-0.004, 0.003], jitter) for name, (_, start) in targets.items()]
    noise = {"joint_angles": math.radians(noise_deg)} if noise_deg > 0 else {}
    plant = ArmWorld.from_body(body, dt=DT, objects=scene, noise=noise, batch_size=batch_size)
    return agent, plant


def planned_arm(batch_size: int = 1, *, substeps: int = 1, iters: int = 5):
    """``build_ie_arm`` of a 3-link arm (100/100/50, ``length_unit`` 100) reaching a ball around a square,
    along a path of postures planned in ``iters`` Adam steps (a rough plan: its warning is silenced)."""
    arm = IEArmSettings(
        body=BodySettings(lengths=[100.0, 100.0, 50.0], init_deg=[90.0, 0.0, 0.0], length_unit=100.0),
        targets=[{"name": "ball", "start": [150.0, 120.0]}],
        obstacles=[{"name": "square", "start": [100.0, 150.0], "radius": 20.0}],
        planner=PlannerSettings(enabled=True, pi=4.0, speed=0.4, waypoints=8, samples=2, restarts=2, iters=iters),
    )
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "planner:", UserWarning)
        agent, plant, _ = build_ie_arm(arm, IntegratorSettings(dt=DT, substeps=substeps), batch_size=batch_size)
    return agent, plant
