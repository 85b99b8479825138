"""``dynamic_inference``: which object is the arm following? Inferred from its own trajectory (``fig:example_inference``).

Described in ``docs/tasks.md``.
"""

from __future__ import annotations

import dataclasses
import math

import torch

from pcaif import ArmWorld, Likelihood, ObjectSpec, Precision, Sensor, SensorMap, Task, Unit
from pcaif.bodies import proprio_noise, proprio_pathway
from pcaif.bodies.arm import HandPositions
from pcaif.config import ConfigError
from pcaif.core import follow_intentions
from pcaif.hybrid import CategoricalCause, HybridAgent, HybridUnit
from pcaif.plants import Observation, PlantWrapper
from pcaif.plotting import Curve, Panel, joint_arm_scene, panel_figure
from pcaif.rollout import section

from ._common import ArmTaskConfig

OBJECTS = ("ball", "square")  #: entity 1 and 2 of the factorised hidden states; cause 0 and 1


class DrivenArm(PlantWrapper):
    """Generative process: an :class:`~pcaif.ArmWorld` whose joint is steered toward a scheduled object.

    The command is ``a = gain · wrap(φ − θ)`` with ``φ`` the polar angle of the followed object and
    ``wrap`` into ``(−π, π]``; the agent's own action is ignored. The followed object starts as
    ``objects[0]`` and alternates at each of ``switch_steps``. ``info`` adds ``followed`` ``(B, 1)``, the
    index of the object steered toward in that step.
    """

    def __init__(self, world: ArmWorld, objects: tuple[str, ...], switch_steps: list[int], gain: float):
        super().__init__(world)
        self.objects, self.switch_steps, self.gain = objects, sorted(switch_steps), gain
        self.t = 0

    def followed(self, t: int) -> int:
        return sum(t >= s for s in self.switch_steps) % len(self.objects)

    def reset(self, seed: int | None = None) -> Observation:
        self.t = 0
        return self.plant.reset(seed)

    def step(self, action: torch.Tensor | None = None) -> tuple[Observation, Observation]:
        index = self.followed(self.t)
        target = self.plant.objects.position[:, index]  # (B, 2)
        error = torch.atan2(target[:, 1], target[:, 0]) - self.plant.angles[:, 0]
        wrapped = torch.atan2(torch.sin(error), torch.cos(error))
        obs, info = self.plant.step((self.gain * wrapped).unsqueeze(-1))
        info = dict(info, followed=torch.full((self.batch_size, 1), float(index), dtype=obs["hand"].dtype))
        self.t += 1
        return obs, info

    def extra_state(self) -> dict:
        return {"t": self.t}

    def load_extra_state(self, state: dict) -> None:
        self.t = state["t"]


@dataclasses.dataclass
class DynamicInferenceConfig(ArmTaskConfig):
    """Attributes:
    length: the arm's one link; arm_init_deg: its initial angle (the agent's belief starts there too).
    ball_start, ball_velocity, square_start, square_velocity: straight-line motion (units a step).
    start_jitter: std of a Gaussian perturbation of both objects' starts (drawn from the plant's generator).
    switch_steps: plant steps at which the followed object changes (ball first).
    drive_gain: ``k_drive`` of the plant's steering (per time unit).
    intention_gain: ``k`` of the agent's reduced priors ``fₘ = k (x_m − x_self)``.
    window: ``T``, steps of evidence accumulation (the paper uses 30).
    prior: ``H_v`` over (ball, square).
    pi_visual: precision of hand and object positions, in units of the arm's length.
    pi_dynamics: ``Πₓ`` of the intention dynamics (``eq:precisions``, also ``Π_{x,m}``).
    noise_visual: std of the position noise (units).
    """

    length: float = 200.0
    arm_init_deg: float = 90.0
    ball_start: list[float] = dataclasses.field(default_factory=lambda: [-30.0, 150.0])
    ball_velocity: list[float] = dataclasses.field(default_factory=lambda: [-0.5, 0.0])
    square_start: list[float] = dataclasses.field(default_factory=lambda: [30.0, 100.0])
    square_velocity: list[float] = dataclasses.field(default_factory=lambda: [0.5, 0.0])
    start_jitter: float = 0.0
    switch_steps: list[int] = dataclasses.field(default_factory=lambda: [200, 400])
    drive_gain: float = 0.5
    intention_gain: float = 0.5
    window: int = 30
    prior: list[float] = dataclasses.field(default_factory=lambda: [0.5, 0.5])
    pi_visual: float = 2.0
    pi_dynamics: float = 2.0
    noise_visual: float = 0.0

    def check(self) -> None:
        super().check()
        self.require_positive("length", "drive_gain", "intention_gain", "window", "pi_visual", "pi_dynamics")
        if len(self.prior) != len(OBJECTS):
            raise ConfigError(f"prior needs {len(OBJECTS)} entries (ball, square), got {self.prior}")
        if any(s < 0 for s in self.switch_steps):
            raise ConfigError(f"switch_steps must be >= 0, got {self.switch_steps}")


class DynamicInferenceTask(Task):
    name = "dynamic_inference"
    summary = "1-DoF arm: infer which of two moving objects it follows, by model reduction (fig:example_inference)"
    config_cls = DynamicInferenceConfig

    @property
    def extent(self) -> float:
        return 2.0 * self.cfg.length

    def build(self):
        cfg = self.cfg
        entities = 1 + len(OBJECTS)
        proprio, proprio_sensor, _ = proprio_pathway(cfg.proprio, cfg.dt, "arm", 1)
        vision = Likelihood(HandPositions(torch.tensor([cfg.length]), cfg.length), Precision(cfg.pi_visual, name="arm/vision"))
        arm = Unit(
            "arm",
            (entities, 1),
            orders=2,
            init_state=math.radians(cfg.arm_init_deg),
            dynamics=follow_intentions(entities, cfg.intention_gain),
            dynamics_precision=Precision(cfg.pi_dynamics, name="arm/dynamics"),
            likelihoods={"proprio": proprio, "vision": vision},
            cause_shape=(len(OBJECTS),),
            batch_size=cfg.batch_size,
        )
        # Laplace precision of x': the dynamics error, plus the observed velocity of the self
        posterior = torch.full((entities, 1), cfg.pi_dynamics)
        posterior[0] += cfg.proprio.pi_vel
        hybrid = HybridUnit(arm, "target", posterior_precision=posterior)
        cause = CategoricalCause(
            "target", len(OBJECTS), window=cfg.window, prior=torch.tensor(cfg.prior), batch_size=cfg.batch_size
        )
        sensors = [proprio_sensor, Sensor(["hand", *OBJECTS], "arm", "vision", scale=1 / cfg.length, stack=True)]
        agent = HybridAgent([arm], hybrids=[hybrid], causes=[cause], dt=cfg.dt, sensors=SensorMap(sensors))
        return agent, self._plant()

    def _plant(self) -> DrivenArm:
        cfg = self.cfg
        objects = [
            ObjectSpec("ball", "ball", "linear", cfg.ball_start, cfg.ball_velocity, cfg.start_jitter, size=10.0),
            ObjectSpec("square", "square", "linear", cfg.square_start, cfg.square_velocity, cfg.start_jitter, size=10.0),
        ]
        noise = proprio_noise(cfg.proprio)
        if cfg.noise_visual > 0:
            noise.update({k: cfg.noise_visual for k in ("hand", *OBJECTS)})
        world = ArmWorld(
            [cfg.length],
            [cfg.arm_init_deg],
            dt=cfg.dt,
            objects=objects,
            noise=noise,
            batch_size=cfg.batch_size,
            device=cfg.device,
        )
        return DrivenArm(world, OBJECTS, cfg.switch_steps, cfg.drive_gain)

    # ------------------------------------------------------------------ metrics
    def windows(self, data) -> dict[str, torch.Tensor]:
        """Per scored window (after the first): ``probs`` ``(W, B, M)`` at its end, ``truth`` ``(W, B)``, ``mixed`` ``(W, B)``."""
        t_len = self.cfg.window
        count = data["mu_v/arm"].shape[0] // t_len
        probs = data["mu_v/arm"][t_len - 1 :: t_len][:count, :, 0]  # (count, B, M): v after each comparison
        followed = data["info/followed"][..., 0].long()  # (T, B), plant step t
        seen = torch.cat([followed[:1], followed[:-1]])  # the motion observed at agent step t
        batch, models = followed.shape[1], len(OBJECTS)
        votes = torch.nn.functional.one_hot(seen[: count * t_len], models).reshape(count, t_len, batch, models).sum(1)
        return {"probs": probs[1:], "truth": votes.argmax(-1)[1:], "mixed": (votes.max(-1).values < t_len)[1:]}

    def metrics(self, data):
        w = self.windows(data)
        if w["truth"].numel() == 0:
            return {"accuracy": None, "windows": 0, "accuracy_unmixed": None, "mean_confidence": None}  # too short to score
        correct = (w["probs"].argmax(-1) == w["truth"]).float()  # (W, B)
        unmixed = ~w["mixed"]
        return {
            "accuracy": float(correct.mean()),
            "windows": int(correct.shape[0]),
            "accuracy_unmixed": float(correct[unmixed].mean()) if unmixed.any() else None,
            "mean_confidence": float(w["probs"].gather(-1, w["truth"].unsqueeze(-1)).mean()),
        }

    def step_metrics(self, t, out, obs, info):
        return {"followed": info["followed"][:, 0]}

    # ------------------------------------------------------------------ plots
    def plot(self, data, out_dir):
        info, deg, causes = section(data, "info"), torch.rad2deg, data["mu_v/arm"][:, 0, 0]  # causes (T, M)
        angles = [Curve("θ (hand)", deg(info["joint_angles"][:, 0, 0]))]
        for m, name in enumerate(OBJECTS):
            angles += [
                Curve(f"φ {name}", deg(torch.atan2(info[name][:, 0, 1], info[name][:, 0, 0]))),
                Curve(f"μ {name}", deg(data["mu_x/arm"][:, 0, 0, m + 1, 0]), ":"),
            ]
        w = self.windows(data)
        ends = [(i + 2) * self.cfg.window - 1 for i in range(w["probs"].shape[0])]
        windows = [
            Curve(f"v {name} at window end", w["probs"][:, 0, m], "o-", x=ends, options={"ms": 3})
            for m, name in enumerate(OBJECTS)
        ]
        panels = [
            Panel("angle (deg)", angles),
            Panel(
                "hidden causes",
                [Curve(f"v {name}", causes[:, m]) for m, name in enumerate(OBJECTS)]
                + [Curve("followed (0 ball, 1 square)", info["followed"][:, 0, 0], "k:", options={"lw": 0.8})],
            ),
            Panel("per window", windows + [Curve("true object", w["truth"][:, 0], "kx", x=ends)]),
        ]
        return [panel_figure(out_dir, "dynamic_inference.png", panels, figsize=(7, 8))]

    def scene(self, data, t):
        objects = [(data["info/ball"][t, 0], "ball", 10.0, "tab:red"), (data["info/square"][t, 0], "square", 10.0, "tab:gray")]
        v = data["mu_v/arm"][t, 0, 0]
        return joint_arm_scene(
            data, t, [self.cfg.length], entities=3, objects=objects, text=f"t={t} v=({float(v[0]):.2f}, {float(v[1]):.2f})"
        )
