"""The one control loop of the library: agent and plant exchange observations and actions."""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass

import torch

from .core.agent import Agent, StepOutput, categorical
from .plants.base import Observation, Plant
from .progress import bar, showing

__all__ = ["Callback", "GradientRecorder", "Recorder", "RolloutResult", "categorical", "rollout", "section"]

log = logging.getLogger(__name__)


class Callback:
    """Hooks called by :func:`rollout`; override what you need."""

    def on_start(self, agent: Agent, plant: Plant, obs: Observation) -> None: ...

    def on_step(self, t: int, out: StepOutput, obs: Observation, info: Observation, agent: Agent) -> None: ...

    def on_end(self) -> None: ...


class Recorder(Callback):
    """Keeps, for every step, the free energy and its terms, the action, every belief and the plant's info.

    After the run, :attr:`data` maps names to stacked CPU tensors ``(T, B, …)``: ``free_energy``,
    ``term/<unit>/<term>``, ``action``, ``mu_x/<unit>``, ``mu_v/<unit>``, ``categorical/<name>``, ``info/<key>``.
    ``categorical/<name>`` holds what an agent with a ``categorical()`` method reports after each step (a
    :class:`~pcaif.hybrid.HybridAgent`: every categorical cause's and hybrid level's ``v``, and its discrete
    model's posteriors; see :func:`categorical`).
    """

    def __init__(self, keep_info: Sequence[str] | None = None):
        self.keep_info = keep_info
        self._rows: dict[str, list[torch.Tensor]] = {}
        self.data: dict[str, torch.Tensor] = {}

    def _add(self, key: str, value: torch.Tensor | None) -> None:
        if value is not None:
            self._rows.setdefault(key, []).append(value.detach().to("cpu", copy=True))

    def on_start(self, agent, plant, obs):
        self._rows.clear()

    def on_step(self, t, out, obs, info, agent):
        self._add("free_energy", out.free_energy)
        for key, value in out.terms.items():
            self._add(f"term/{key}", value)
        self._add("action", out.action)
        for name, (mu_x, mu_v) in agent.beliefs().items():
            self._add(f"mu_x/{name}", mu_x)
            self._add(f"mu_v/{name}", mu_v)
        for name, probs in categorical(agent).items():
            self._add(f"categorical/{name}", probs)
        for key, value in info.items():
            if self.keep_info is None or key in self.keep_info:
                self._add(f"info/{key}", value)

    def on_end(self):
        self.data = {k: torch.stack(v) for k, v in self._rows.items()}


def section(data: dict[str, torch.Tensor], prefix: str) -> dict[str, torch.Tensor]:
    """``{"info/hand": …}`` → ``{"hand": …}`` for one prefix of the :class:`Recorder` data."""
    head = prefix.rstrip("/") + "/"
    return {k[len(head) :]: v for k, v in data.items() if k.startswith(head)}


class GradientRecorder(Callback):
    """Keeps, each step, what every energy term contributes to the update of one unit's beliefs.

    After step ``t`` it evaluates ``−∂E/∂μ̃`` of each term at the current beliefs and the next observations
    (:meth:`Agent.gradient_components`; the sensors are read without being advanced), i.e. the forces
    of the next update. :attr:`data` maps ``grad/<unit>/<term>`` to ``(T, B, K, *S)`` (states) and
    ``grad_v/<unit>/<term>`` to the causes' share. One autograd call per term and step: for plots.
    """

    def __init__(self, unit: str):
        self.unit = unit
        self._rows: dict[str, list[torch.Tensor]] = {}
        self.data: dict[str, torch.Tensor] = {}

    def on_start(self, agent, plant, obs):
        self._rows.clear()

    def on_step(self, t, out, obs, info, agent):
        inputs, _ = agent.sensors.read(obs)
        for term, grads in agent.gradient_components(inputs).items():
            g_x, g_v = grads[self.unit]
            self._rows.setdefault(f"grad/{self.unit}/{term}", []).append(-g_x.detach().cpu())
            if g_v is not None:
                self._rows.setdefault(f"grad_v/{self.unit}/{term}", []).append(-g_v.detach().cpu())

    def on_end(self):
        self.data = {k: torch.stack(v) for k, v in self._rows.items()}


@dataclass
class RolloutResult:
    steps: int
    wall_s: float  #: the whole loop, callbacks included
    compute_s: float  #: agent and plant steps only
    last: StepOutput | None

    @property
    def ms_per_step(self) -> float:
        """Agent and plant time per cycle (callbacks excluded), in milliseconds."""
        return 1000.0 * self.compute_s / max(self.steps, 1)


def rollout(
    agent: Agent,
    plant: Plant,
    steps: int,
    *,
    seed: int | None = None,
    callbacks: Sequence[Callback] = (),
    progress: bool | None = None,
    reset: bool = True,
) -> RolloutResult:
    """Run ``steps`` perception–action cycles.

    Each cycle: the agent reads the current observations, updates its beliefs and action
    (:meth:`Agent.step`), and the plant applies the action. With ``reset`` the plant is reset with
    ``seed`` first (the agent is left as it is, so a checkpointed agent can continue).

    Args:
        progress: a tqdm bar of the steps (:func:`pcaif.progress.bar`): ``None`` shows one once the run has
            taken :data:`~pcaif.progress.PROGRESS_DELAY_S`, ``True`` from the start, ``False`` none. It also
            holds for the status lines of what runs inside the steps (an update compiled at its first call).

    Returns:
        the number of steps, the wall and compute times and the last step's output.
    """
    obs = plant.reset(seed) if reset else plant.last_observation
    for cb in callbacks:
        cb.on_start(agent, plant, obs)
    out = None
    compute = 0.0
    start = time.perf_counter()
    with showing(progress):
        for t in bar(range(steps), desc="rollout", show=progress):
            tick = time.perf_counter()
            out = agent.step(obs)
            obs, info = plant.step(out.action)
            compute += time.perf_counter() - tick
            for cb in callbacks:
                cb.on_step(t, out, obs, info, agent)
    wall = time.perf_counter() - start
    for cb in callbacks:
        cb.on_end()
    log.debug("rollout: %d steps in %.3f s", steps, wall)
    return RolloutResult(steps, wall, compute, out)
