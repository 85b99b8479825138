"""Speed of the discrete agent: agent-steps/s on grid worlds, against pymdp measured in the same run.

One agent-step is state inference, policy inference (the expected free energy of every policy) and
action selection, plus the next empirical prior. Grid worlds of 5×5 and 7×7 cells, policies of length 2
and 3 over five moves (25 and 125 policies), batch 1 and a large batch. Observations are a fixed
sequence of cells (open loop), the same for both libraries. pymdp runs its step (``infer_states``,
``infer_policies``, ``sample_action``, ``update_empirical_prior``) jitted with ``equinox.filter_jit``, in a
Python loop, float32; it is skipped when not installed. Every measurement runs in a fresh process: XLA's
worker threads, once started, keep competing with torch's for the cores.

Both libraries get ``--threads`` threads (default 1: torch's intra-op threads and XLA's Eigen pool). On
a machine whose cores are shared, two threads can be orders of magnitude slower whenever another process
holds a core (the thread pools wait for each other), which swamps the comparison.

    python benchmarks/bench_discrete.py [--batch 1024] [--seconds 1.5] [--threads 1] [--compile] [--no-pymdp]
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor

import torch
from _results import write_results

from pcaif.discrete import DiscreteAgent, DiscreteModel, Policies, grid_world

WARMUP_STEPS = 5
CONFIGS = [(5, 2), (5, 3), (7, 2), (7, 3)]  # (grid side, policy length)


def _world(side: int):
    return grid_world(side, side, goal=(side - 1, side - 1), dtype=torch.float32)


def _timed(step, seconds: float) -> float:
    """Steps per second of ``step(t)`` over about ``seconds`` (after a warm-up)."""
    for t in range(WARMUP_STEPS):
        step(t)
    n, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        step(n)
        n += 1
    return n / (time.perf_counter() - start)


def measure_pcaif(side: int, horizon: int, batch: int, seconds: float, compiled: bool, threads: int) -> float:
    """Agent-steps per second of :class:`DiscreteAgent`."""
    torch.set_num_threads(threads)
    w = _world(side)
    model = DiscreteModel(w.A, w.B, w.C, w.D, dtype=torch.float32)
    agent = DiscreteAgent(model, Policies.enumerate(model.num_controls, horizon), w.modalities, batch_size=batch)
    if compiled:
        agent.compile_update()
    cells = side * side
    base = torch.arange(batch)

    def step(t):
        agent.step({"cell": (base + t) % cells})

    with torch.inference_mode():
        return batch * _timed(step, seconds)


def measure_pymdp(side: int, horizon: int, batch: int, seconds: float, threads: int) -> float:
    """Agent-steps per second of pymdp's ``Agent`` (jitted step, Python loop)."""
    if threads == 1:  # before jax is imported in this (fresh) process
        os.environ["XLA_FLAGS"] = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
    import equinox as eqx
    import jax
    import jax.numpy as jnp
    from pymdp.agent import Agent

    w = _world(side)
    agent = Agent(
        A=[jnp.asarray(a.numpy()) for a in w.A],
        B=[jnp.asarray(b.numpy()) for b in w.B],
        C=[jnp.asarray(c.numpy()) for c in w.C],
        D=[jnp.asarray(d.numpy()) for d in w.D],
        policy_len=horizon,
        batch_size=batch,
        sampling_mode="marginal",
        action_selection="deterministic",
    )

    @eqx.filter_jit
    def step(agent, obs, prior):
        qs = agent.infer_states(obs, empirical_prior=prior)
        q_pi, _ = agent.infer_policies(qs)
        action = agent.sample_action(q_pi)
        return agent.update_empirical_prior(action, qs)

    cells = side * side
    base = jnp.arange(batch)
    state = {"prior": agent.D}

    def run(t):
        state["prior"] = step(agent, [(base + t) % cells], state["prior"])
        jax.block_until_ready(state["prior"])

    return batch * _timed(run, seconds)


def isolated(fn, *args) -> float:
    """``fn(*args)`` in a fresh (spawned) process, so that neither library's thread pool disturbs the other."""
    with ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn")) as pool:
        return pool.submit(fn, *args).result()


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=1024, help="the large batch")
    parser.add_argument("--seconds", type=float, default=1.5, help="timed seconds per measurement")
    parser.add_argument("--threads", type=int, default=1, help="threads of each library")
    parser.add_argument("--compile", action="store_true", help="also the torch.compile-d step")
    parser.add_argument("--no-pymdp", action="store_true")
    args = parser.parse_args(argv)
    try:
        import pymdp  # noqa: F401
    except ImportError:
        args.no_pymdp = True
    print(f"torch {torch.__version__}, {args.threads} thread(s) each, {os.cpu_count()} cores; agent-steps/s (higher is better)")
    print(f"{'world':6s} {'T':>2s} {'P':>4s} {'batch':>6s} {'pcaif':>10s} {'compiled':>10s} {'pymdp':>10s} {'ratio':>6s}")
    rows = []
    for side, horizon in CONFIGS:
        for batch in (1, args.batch):
            ours = isolated(measure_pcaif, side, horizon, batch, args.seconds, False, args.threads)
            comp = (
                isolated(measure_pcaif, side, horizon, batch, args.seconds, True, args.threads) if args.compile else float("nan")
            )
            theirs = float("nan") if args.no_pymdp else isolated(measure_pymdp, side, horizon, batch, args.seconds, args.threads)
            row = {"world": f"{side}x{side}", "horizon": horizon, "policies": 5**horizon, "batch": batch}
            row.update({"pcaif": ours, "pcaif_compiled": comp, "pymdp": theirs})
            rows.append(row)
            best = max(ours, comp) if args.compile else ours
            print(
                f"{row['world']:6s} {horizon:2d} {5**horizon:4d} {batch:6d} {ours:10.0f} {comp:10.0f} {theirs:10.0f} {best / theirs:6.1f}"
            )
    write_results("bench_discrete", rows)
    return rows


if __name__ == "__main__":
    main()
