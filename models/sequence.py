"""``sequence``: a 4-DoF arm touches three targets in the order preferred by a discrete model (``fig:interface``).

Described in ``docs/tasks.md``.
"""

from __future__ import annotations

import dataclasses
import itertools

import torch

from pcaif import (
    ArmWorld,
    Likelihood,
    ObjectSpec,
    Precision,
    Sensor,
    SensorMap,
    Unit,
)
from pcaif.bodies import proprio_noise, proprio_pathway
from pcaif.bodies.arm import HandPositions
from pcaif.config import ConfigError
from pcaif.core import copy_intentions
from pcaif.discrete import DiscreteAgent, DiscreteModel, DiscreteSettings, Policies
from pcaif.hybrid import CategoricalCause, HybridAgent, HybridUnit, WindowPlanner, with_stay
from pcaif.plants import Observation, PlantWrapper
from pcaif.plotting import Curve, Panel, joint_arm_scene, panel_figure
from pcaif.rollout import section

from ._common import ArmTask, ArmTaskConfig

TARGETS = ("t1", "t2", "t3")  #: entities 1–3 of the hidden states; intentions and contacts 1–3 (0: stay / none)
N = 1 + len(TARGETS)
MODALITIES = ("contact", "intention", "progress")
NEVER = -(10**9)  #: "no touch yet" in the contact memory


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


def sequence_planner(model: DiscreteModel, horizon: int, gamma: float, contact, batch_size: int) -> WindowPlanner:
    """The discrete level: plans over the goals with ``horizon``-step policies of precision ``gamma``, observing the
    goal cause's evidence as the ``intention`` modality and ``contact()`` ``(B,)`` as the ``contact`` one."""
    policies = Policies.enumerate([N], horizon)
    agent = DiscreteAgent(model, policies, list(MODALITIES), settings=DiscreteSettings(gamma=gamma), batch_size=batch_size)
    return WindowPlanner(agent, "intention", lambda: {"contact": contact()})


class SequenceWorld(PlantWrapper):
    """Generative process: an :class:`~pcaif.ArmWorld` with static targets, one of them moved at ``move_step``.

    Adds ``contact`` ``(B, 1)``: the target touched most recently within the last ``hold`` steps
    (1–3; 0 = none), a contact sensor with a memory, so that a reading once a window sees brief touches.
    """

    def __init__(self, world: ArmWorld, move: tuple[int, int, list[float]], hold: int):
        super().__init__(world)
        self.hold = hold
        self.move_index, self.move_step, self.moved_to = move
        self.t = 0

    def _with_contact(self, obs: Observation) -> Observation:
        touched = torch.cat([obs[f"touch_{k}"] for k in TARGETS], -1) > 0.5  # (B, 3)
        self.last_touch = torch.where(touched, torch.full_like(self.last_touch, self.t), self.last_touch)
        recent = (self.t - self.last_touch) < self.hold
        latest = torch.where(recent, self.last_touch, torch.full_like(self.last_touch, NEVER)).argmax(-1) + 1
        obs["contact"] = torch.where(recent.any(-1), latest, 0).unsqueeze(-1).to(obs["hand"].dtype)
        return obs

    def reset(self, seed: int | None = None) -> Observation:
        self.t = 0
        obs = self.plant.reset(seed)
        self.last_touch = torch.full((self.batch_size, len(TARGETS)), NEVER, dtype=torch.long, device=obs["hand"].device)
        return self._with_contact(obs)

    def step(self, action: torch.Tensor | None = None) -> tuple[Observation, Observation]:
        if self.t == self.move_step:
            positions = self.plant.objects.position
            positions[:, self.move_index] = torch.tensor(self.moved_to).to(positions)
        self.t += 1
        obs, info = self.plant.step(action)
        obs = self._with_contact(obs)
        return obs, dict(info, contact=obs["contact"])

    def extra_state(self) -> dict:
        return {"t": self.t, "last_touch": self.last_touch.clone()}

    def load_extra_state(self, state: dict) -> None:
        self.t, self.last_touch = state["t"], state["last_touch"].clone()


@dataclasses.dataclass
class SequenceConfig(ArmTaskConfig):
    """Attributes:
    lengths, arm_init_deg: the arm.
    t1, t2, t3: target positions; start_jitter: std of a perturbation of each (plant generator).
    order: the wanted order of the targets (a permutation of 1, 2, 3), encoded in ``C`` only.
    move_target, move_step, moved_to: the target moved mid-task, when, and where to.
    touch_radius: contact distance.
    window: ``T``, continuous steps a discrete step (also the contact sensor's memory).
    rho: the discrete model's probability that a window reaches the goal.
    touch_noise: probability mass of the contact likelihood spread over all outcomes.
    step_preference, wrong_preference, stay_preference: ``C`` of the k-th wanted transition
        (``k · step_preference``), of every other pair, and of the stay intention.
    horizon, gamma: policy depth and precision of the discrete level.
    pi_visual, pi_dynamics: precision of the positions (in units of the reach) and ``Πₓ``.
    """

    lengths: list[float] = dataclasses.field(default_factory=lambda: [100.0, 140.0, 180.0, 80.0])
    arm_init_deg: list[float] = dataclasses.field(default_factory=lambda: [40.0, 30.0, 20.0, 10.0])
    t1: list[float] = dataclasses.field(default_factory=lambda: [280.0, 200.0])
    t2: list[float] = dataclasses.field(default_factory=lambda: [-220.0, 260.0])
    t3: list[float] = dataclasses.field(default_factory=lambda: [220.0, -220.0])
    start_jitter: float = 0.0
    order: list[int] = dataclasses.field(default_factory=lambda: [1, 2, 3])
    move_target: int = 3
    move_step: int = 105
    moved_to: list[float] = dataclasses.field(default_factory=lambda: [-100.0, -330.0])
    touch_radius: float = 30.0
    window: int = 10
    rho: float = 0.5
    touch_noise: float = 0.05
    step_preference: float = 6.0
    wrong_preference: float = -12.0
    stay_preference: float = -0.1
    horizon: int = 3
    gamma: float = 4.0
    pi_visual: float = 3.0
    pi_dynamics: float = 0.5

    def check(self) -> None:
        super().check()
        if len(self.arm_init_deg) != len(self.lengths):
            raise ConfigError(f"arm_init_deg needs {len(self.lengths)} entries (one per length)")
        if sorted(self.order) != [1, 2, 3]:
            raise ConfigError(f"order must be a permutation of [1, 2, 3], got {self.order}")
        if self.move_target not in (1, 2, 3):
            raise ConfigError(f"move_target must be 1, 2 or 3, got {self.move_target}")
        if not 0 < self.rho <= 1 or not 0 < self.touch_noise < 1:
            raise ConfigError(f"rho must be in (0, 1] and touch_noise in (0, 1), got {self.rho}, {self.touch_noise}")
        self.require_positive("touch_radius", "window", "horizon", "gamma", "pi_visual", "pi_dynamics")


class SequenceTask(ArmTask):
    name = "sequence"
    summary = "4-DoF arm: touch three targets in the order of a discrete model's preferences C (fig:interface)"
    config_cls = SequenceConfig

    def build(self):
        cfg = self.cfg
        arm, hybrid = self._arm()
        stay = torch.zeros(N)
        stay[0] = 1.0
        cause = CategoricalCause("goal", N, window=cfg.window, prior=stay, batch_size=cfg.batch_size)
        plant = self._plant()
        self.planner = sequence_planner(self._discrete_model(), cfg.horizon, cfg.gamma, self._contact(plant), cfg.batch_size)
        _, proprio_sensor, action_map = proprio_pathway(cfg.proprio, cfg.dt, "arm", len(cfg.lengths))
        vision = Sensor(["hand", *TARGETS], "arm", "vision", scale=1 / sum(cfg.lengths), stack=True)
        agent = HybridAgent(
            [arm],
            hybrids=[hybrid],
            causes=[cause],
            listeners=[self.planner],
            dt=cfg.dt,
            sensors=SensorMap([proprio_sensor, vision]),
            action_map=action_map,
            dt_action=cfg.proprio.dt_action,
        )
        return agent, plant

    def _arm(self) -> tuple[Unit, HybridUnit]:
        cfg = self.cfg
        joints = len(cfg.lengths)
        lengths = torch.tensor(cfg.lengths)
        proprio, _, _ = proprio_pathway(cfg.proprio, cfg.dt, "arm", joints)
        vision = Likelihood(HandPositions(lengths, float(lengths.sum())), Precision(cfg.pi_visual, name="arm/vision"))
        arm = Unit(
            "arm",
            (N, joints),
            orders=2,
            init_state=torch.deg2rad(torch.tensor(cfg.arm_init_deg)).expand(N, joints),
            dynamics=with_stay(copy_intentions(N, joints, list(range(1, N))), first=True),
            dynamics_precision=Precision(cfg.pi_dynamics, name="arm/dynamics"),
            likelihoods={"proprio": proprio, "vision": vision},
            cause_shape=(N,),
            batch_size=cfg.batch_size,
        )
        posterior = torch.full((N, joints), cfg.pi_dynamics)  # Laplace precision of x'
        posterior[0] += cfg.proprio.pi_vel  # the self's velocity is observed
        return arm, HybridUnit(arm, "goal", posterior_precision=posterior)

    def _discrete_model(self) -> DiscreteModel:
        cfg = self.cfg
        preferences = sequence_preferences(cfg.order, cfg.step_preference, cfg.wrong_preference, cfg.stay_preference)
        start = torch.zeros(N**3)
        start[state_index(0, 0, 0)] = 1.0
        A, B = sequence_likelihoods(cfg.touch_noise), [sequence_transitions(cfg.rho)]
        return DiscreteModel(A, B, preferences, [start], device=cfg.device)

    @staticmethod
    def _contact(plant: SequenceWorld):
        return lambda: plant.last_observation["contact"][:, 0].long()  # what the agent sees at this step

    def _plant(self) -> SequenceWorld:
        cfg = self.cfg
        objects = [
            ObjectSpec(k, "ball", "static", getattr(cfg, k), start_jitter=cfg.start_jitter, size=cfg.touch_radius / 2)
            for k in TARGETS
        ]
        world = ArmWorld(
            cfg.lengths,
            cfg.arm_init_deg,
            dt=cfg.dt,
            objects=objects,
            touch_radius=cfg.touch_radius,
            noise=proprio_noise(cfg.proprio),
            batch_size=cfg.batch_size,
            device=cfg.device,
        )
        return SequenceWorld(world, (cfg.move_target - 1, cfg.move_step, cfg.moved_to), cfg.window)

    # ------------------------------------------------------------------ metrics
    def first_touches(self, data) -> torch.Tensor:
        """``(B, 3)`` step of each target's first touch, in the order of ``C`` (−1: never)."""
        info = section(data, "info")
        touched = torch.stack([info[f"touch_t{k}"][..., 0] for k in self.cfg.order], -1) > 0.5  # (T, B, 3)
        first = touched.int().argmax(0)
        return torch.where(touched.any(0), first, torch.full_like(first, -1))

    def metrics(self, data):
        first = self.first_touches(data)  # (B, 3)
        done = (first >= 0).all(-1)
        success = done & (first[:, 1:] > first[:, :-1]).all(-1)
        gaps = torch.diff(first.float(), dim=-1, prepend=torch.zeros(first.shape[0], 1))  # (B, 3)
        ok = success.unsqueeze(-1).float()
        return {
            "success": float(success.float().mean()),
            "steps_per_target": (gaps * ok).sum(0).div(ok.sum().clamp_min(1)).tolist() if success.any() else None,
            "first_touch": first.float().mean(0).tolist(),
            "replans": float(self.planner.replans.float().mean()) if hasattr(self, "planner") else None,
        }

    def step_metrics(self, t, out, obs, info):
        return {f"hand_{k}_dist": (info["hand"] - info[k]).norm(dim=-1) for k in TARGETS}

    # ------------------------------------------------------------------ plots
    def plot(self, data, out_dir):
        info, cfg = section(data, "info"), self.cfg
        panels = [
            Panel(
                "distance",
                [Curve(f"|hand − {k}|", (info["hand"][:, 0] - info[k][:, 0]).norm(dim=-1)) for k in TARGETS],
                hlines=[cfg.touch_radius],
                vlines=[(cfg.move_step, f"t{cfg.move_target} moved")],
            ),
            Panel(
                "hidden causes", [Curve(f"v {name}", data["mu_v/arm"][:, 0, 0, m]) for m, name in enumerate(("stay", *TARGETS))]
            ),
            Panel("contact", [Curve("contact (0 none)", info["contact"][:, 0, 0])]),
        ]
        return [panel_figure(out_dir, "sequence.png", panels, figsize=(7, 8))]

    def scene(self, data, t):
        colours = ("tab:red", "tab:green", "tab:orange")
        objects = [(data[f"info/{k}"][t, 0], "ball", self.cfg.touch_radius / 2, c) for k, c in zip(TARGETS, colours, strict=True)]
        goal = ("stay", *TARGETS)[int(data["mu_v/arm"][t, 0, 0].argmax())]
        return joint_arm_scene(data, t, self.cfg.lengths, objects=objects, text=f"t={t} goal={goal}")
