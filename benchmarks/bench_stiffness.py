"""Stiffness without substeps: Euler substeps against the linearly implicit step on the IE arm.

Two tables, on one thread.

* Stability: an arm reaching a ball, the 4-link arm of ``docs/ie_arm.md`` (ball at (200, 150)) and the
  8-link tree of ``deep_reach``, over ``Π_e`` (at ``dt`` 0.3) and over ``dt`` (at ``Π_e`` 0.75; ``dt`` is
  also the plant's step). For each: ``δ λ_max``, the step times the largest eigenvalue of the agent's
  Hessian at the first observation (Euler needs it below 2); Euler in 1 substep; Euler in the fewest
  substeps of 1, 2, 4, … 64 that does not diverge, and, when more, in the fewest that bring ``δ λ_max``
  per substep to 1 or less (well inside the stable range); the implicit step in 1 substep, its Hessian
  computed every step and every ``--every`` steps. A row gives the step a run diverged at, or the final hand
  error, the first step within ``reach_tolerance`` and the step from which it stays there, and ms a cycle.
* Cost: ms per agent update (every substep of one plant step, on a fixed observation), 4 and 8 links,
  batch 1 and 64: Euler in 1 substep at ``Π_e`` 0.75, and at ``Π_e`` 3 Euler in the substeps the
  stability table needed and the implicit step.

    python benchmarks/bench_stiffness.py [--steps 300] [--every 4] [--quick]
"""

from __future__ import annotations

import argparse
import time

import torch
from _results import write_results
from _timing import time_update

from pcaif.bodies import IEArmSettings, IELinkSettings, build_ie_arm
from pcaif.core.errors import DivergenceError
from pcaif.core.integrators import LinearlyImplicitEuler, per_agent_hessian
from pcaif.core.settings import IntegratorSettings
from pcaif.core.unit import flatten_beliefs
from pcaif.core.update import leaves
from pcaif.runner import resolve_config

SUBSTEPS = (1, 2, 4, 8, 16, 32, 64)  #: Euler substeps tried, fewest first
PI_GRID = (0.5, 0.75, 1.0, 1.5, 3.0, 10.0, 30.0)  #: ``Π_e`` at dt 0.3
DT_GRID = (0.1, 0.2, 0.3, 0.4, 0.6, 1.0)  #: ``dt`` at ``Π_e`` 0.75
STIFF_PI = 3.0  #: the ``Π_e`` of the cost table (the preset ``stiff_ie``)
BATCHES = (1, 64)


def arm_settings(links: int, pi: float) -> IEArmSettings:
    """The 4-link arm and its ball, or ``deep_reach``'s 8-link tree, at ``Π_e = pi``."""
    if links == 4:
        return IEArmSettings(targets=[{"name": "ball", "start": [200.0, 150.0]}], ie=IELinkSettings(pi_extrinsic=pi))
    return resolve_config("deep_reach", {"ie.pi_extrinsic": pi})


def build(links: int, pi: float, dt: float, method: str, substeps: int, batch: int = 1, every: int = 1):
    """``(agent, plant, reaching link, reach tolerance)``."""
    arm = arm_settings(links, pi)
    integrator = IntegratorSettings(dt=dt, substeps=substeps, method=method, hessian_every=every)
    agent, plant, target_links = build_ie_arm(arm, integrator, batch_size=batch)
    agent.integrator = integrator.make_integrator()  # build_ie_arm passes dt and substeps only
    return agent, plant, target_links[0], arm.reach_tolerance


def stiffness(links: int, pi: float, dt: float) -> float:
    """``dt λ_max`` of the agent's Hessian at its initial beliefs and the first observation."""
    agent, plant, _, _ = build(links, pi, dt, "euler", 1)
    inputs, _ = agent.sensors.read(plant.reset(0))
    beliefs = leaves(agent.beliefs())
    wrt = flatten_beliefs(beliefs)[0]
    with torch.enable_grad():
        grads = torch.autograd.grad(agent.free_energy(inputs, beliefs)[0].sum(), wrt, create_graph=True)
        hessian = per_agent_hessian(grads, wrt).detach()
    return dt * torch.linalg.eigvalsh(hessian).max().item()


def reach(links: int, pi: float, dt: float, method: str, substeps: int, steps: int, every: int = 1) -> dict:
    """One run: ``status``, the step it diverged at or ``final_error``, ``reach_step``, ``settle_step``, ``ms``."""
    agent, plant, link, tolerance = build(links, pi, dt, method, substeps, every=every)
    obs, errors = plant.reset(0), []
    start = time.perf_counter()
    try:
        for _ in range(steps):
            out = agent.step(obs)
            obs, _ = plant.step(out.action)
            errors.append((obs["ends"][:, link] - obs["ball"]).norm(dim=-1).max().item())
    except DivergenceError as err:  # the step whose update had NaN/Inf, in the beliefs or else the action
        return {
            "status": "diverged",
            "diverged_at": len(errors),
            "diverged_in": "action" if str(err).startswith("action") else "beliefs",
        }
    within = [e < tolerance for e in errors]
    settle = next((t for t in range(len(within)) if all(within[t:])), None)
    return {
        "status": "ok",
        "final_error": errors[-1],
        "reach_step": within.index(True) if any(within) else None,
        "settle_step": settle,
        "ms_per_step": 1000 * (time.perf_counter() - start) / steps,
    }


def fewest_substeps(links: int, pi: float, dt: float, steps: int) -> tuple[int, dict]:
    """The fewest Euler substeps of :data:`SUBSTEPS` whose run does not diverge, and that run."""
    for substeps in SUBSTEPS:
        run = reach(links, pi, dt, "euler", substeps, steps)
        if run["status"] == "ok":
            return substeps, run
    return SUBSTEPS[-1], run


def stability_rows(links: int, grid: list[tuple[float, float]], steps: int, every: int) -> list[dict]:
    rows = []
    for pi, dt in grid:
        base = {"table": "stability", "links": links, "pi_e": pi, "dt": dt, "dt_lambda_max": stiffness(links, pi, dt)}
        substeps, euler_k = fewest_substeps(links, pi, dt, steps)
        runs = [("euler", 1, 1, euler_k if substeps == 1 else reach(links, pi, dt, "euler", 1, steps))]
        runs += [("euler", substeps, 1, euler_k)] if substeps > 1 else []
        well_inside = next((k for k in SUBSTEPS if base["dt_lambda_max"] / k <= 1), SUBSTEPS[-1])  # δλ_max / K <= 1
        if well_inside > substeps:
            runs.append(("euler", well_inside, 1, reach(links, pi, dt, "euler", well_inside, steps)))
        runs += [("implicit", 1, k, reach(links, pi, dt, "implicit", 1, steps, k)) for k in sorted({1, every})]
        for method, k_sub, k_every, run in runs:
            rows.append(base | {"method": method, "substeps": k_sub, "hessian_every": k_every} | run)
            print_stability(rows[-1])
    return rows


def print_stability(row: dict) -> None:
    if row["status"] == "diverged":
        outcome = f"diverged at step {row['diverged_at']} ({row['diverged_in']})"
    else:
        outcome = (
            f"err {row['final_error']:7.2f}  reach {_step(row['reach_step'])}  settle {_step(row['settle_step'])}"
            f"  {row['ms_per_step']:7.1f} ms"
        )
    print(
        f"{row['links']:5d} {row['pi_e']:6.2f} {row['dt']:5.2f} {row['dt_lambda_max']:7.2f}  {row['method']:8s} "
        f"{row['substeps']:3d} {row['hessian_every']:3d}  {outcome}"
    )


def _step(step: int | None) -> str:
    return f"{'-':>4s}" if step is None else f"{step:4d}"


def cost_rows(substeps: dict[int, int], steps: int, every: int) -> list[dict]:
    """ms per update: Euler 1 substep at Π_e 0.75; at Π_e 3, Euler in ``substeps[links]`` and implicit."""
    rows = []
    for links in sorted(substeps):
        for batch in BATCHES:
            cases = [("euler", 0.75, 1, 1), ("euler", STIFF_PI, substeps[links], 1)]
            cases += [("implicit", STIFF_PI, 1, k) for k in sorted({1, every})]
            for method, pi, k_sub, k_every in cases:
                agent, plant, _, _ = build(links, pi, 0.3, method, k_sub, batch, k_every)
                ms = time_update(agent, plant, steps)
                n = sum(t[0].numel() for t in flatten_beliefs(agent.beliefs())[0])
                row = {"table": "cost", "links": links, "batch": batch, "beliefs": n, "pi_e": pi, "method": method}
                rows.append(row | {"substeps": k_sub, "hessian_every": k_every, "update_ms": ms})
                print(f"{links:5d} {batch:5d} {n:4d} {pi:6.2f}  {method:8s} {k_sub:3d} {k_every:3d}  {ms:8.2f} ms")
    return rows


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=300, help="plant steps a run (default 300)")
    parser.add_argument("--every", type=int, default=4, help="also run the implicit step with its Hessian every N steps")
    parser.add_argument("--timing-steps", type=int, default=50, help="updates timed a cost row (default 50)")
    parser.add_argument("--quick", action="store_true", help="one Π_e and one dt, 4 links (a smoke run)")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    LinearlyImplicitEuler(args.every)  # reject a bad --every before any run
    grid = [(pi, 0.3) for pi in PI_GRID] + [(0.75, dt) for dt in DT_GRID if dt != 0.3]
    grid, bodies = ([(STIFF_PI, 0.3)], (4,)) if args.quick else (grid, (4, 8))
    print(f"torch {torch.__version__}, {torch.get_num_threads()} thread(s), {args.steps} steps a run")
    print(f"{'links':>5s} {'Π_e':>6s} {'dt':>5s} {'δλmax':>7s}  {'method':8s} {'K':>3s} {'H/':>3s}  outcome")
    rows, needed = [], {}
    for links in bodies:
        rows += stability_rows(links, grid, args.steps, args.every)
        stiff = [r for r in rows if r["links"] == links and r["pi_e"] == STIFF_PI and r["dt"] == 0.3 and r["method"] == "euler"]
        needed[links] = min(r["substeps"] for r in stiff if r["status"] == "ok")  # the fewest stable
    print(f"\n{'links':>5s} {'batch':>5s} {'N':>4s} {'Π_e':>6s}  {'method':8s} {'K':>3s} {'H/':>3s}  update")
    rows += cost_rows(needed, args.timing_steps, args.every)
    write_results("bench_stiffness", rows)
    return rows


if __name__ == "__main__":
    main()
