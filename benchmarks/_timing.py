"""Timing shared by the benchmarks: compile (optionally), warm up, then time a rollout."""

from __future__ import annotations

import time

import torch

from pcaif import rollout

WARMUP_STEPS = 10  #: steps run before timing (allocator, caches)


def time_rollout(agent, plant, steps: int, compiled: bool) -> tuple[float, float]:
    """``(ms per perception–action cycle, seconds spent compiling)`` of ``agent`` on ``plant``."""
    compile_s = 0.0
    if compiled:
        torch._dynamo.reset()  # each agent is a new graph: don't let earlier ones exhaust the recompile limit
        start = time.perf_counter()
        agent.compile_update()
        rollout(agent, plant, 3, progress=False)
        compile_s = time.perf_counter() - start
    rollout(agent, plant, WARMUP_STEPS, progress=False)
    return rollout(agent, plant, steps, progress=False).ms_per_step, compile_s


def time_update(agent, plant, steps: int) -> float:
    """ms per call of ``agent.update`` alone (the inference and action of one plant step, every substep),
    on a fixed observation: the agent's own cost, without the plant, the sensors and the recording."""
    rollout(agent, plant, WARMUP_STEPS, progress=False)
    inputs, _ = agent.sensors.read(plant.observe()[0])
    beliefs, action = agent.beliefs(), agent.action
    for _ in range(WARMUP_STEPS):
        agent.update(inputs, beliefs, action)
    start = time.perf_counter()
    for _ in range(steps):
        agent.update(inputs, beliefs, action)
    return 1000 * (time.perf_counter() - start) / steps


def time_step(agent, plant, steps: int) -> float:
    """ms per :meth:`~pcaif.Agent.step` on a fixed observation: the update with the sensors, the checks of
    the inputs and of the new beliefs, and their storing; without the plant and the recording."""
    rollout(agent, plant, WARMUP_STEPS, progress=False)
    obs = plant.observe()[0]
    for _ in range(WARMUP_STEPS):
        agent.step(obs)
    start = time.perf_counter()
    for _ in range(steps):
        agent.step(obs)
    return 1000 * (time.perf_counter() - start) / steps
