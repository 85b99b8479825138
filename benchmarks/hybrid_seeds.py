"""Per-seed outcomes of the two deep hybrid tasks (issue 15) on the tuning seeds 0-9 and the report seeds 100-109.

    python benchmarks/hybrid_seeds.py            # both tasks, both seed sets (about 5 minutes on 2 cores)
    python benchmarks/hybrid_seeds.py --tasks tool_use --lags   # and tool_use's lag stage by stage (stage_lags)
    python benchmarks/hybrid_seeds.py --tasks tool_use --lags --first-seeds 0 --results hybrid_seeds_tuning  # 0-9 only

Each task runs its ten scenes as one batch (``--set seeds=10``, from seed 0 and from seed 100), single-threaded, as
configured; the rows are the metrics ``docs/tasks.md`` tabulates. Results: ``benchmarks/results/hybrid_seeds.json``
(``--results NAME``: ``NAME.json``, e.g. for a run on the tuning seeds alone).
"""

from __future__ import annotations

import argparse
import os

from _results import write_results

KEYS = {
    "pick_and_place": ["first_in_reach", "steps_to_pick", "steps_to_place", "drops", "successes", "median_steps_to_pick"],
    "tool_use": [
        "steps_to_grasp",
        "steps_to_ball",
        "mean_tip_ball_dist_last500",
        "tool_length_error_rel",
        "goal_met",
        "median_tip_ball_dist_last500",
    ],
}
FIRST_SEEDS = (0, 100)  #: tuning seeds 0-9, report seeds 100-109
MAX_SHIFT = 60  #: the longest lag (steps) :func:`best_shift` looks for


def best_shift(leader, follower, window: int, max_shift: int = MAX_SHIFT):
    """The lag of ``follower`` behind ``leader`` (both ``(T, B, 2)``) over the last ``window`` steps: per scene the shift
    ``s`` in ``0..max_shift`` that minimises the mean ``|follower(t) − leader(t − s)|``, and that mean at ``s = 0``."""
    import torch

    steps = leader.shape[0]
    max_shift = min(max_shift, steps // 2)
    window = min(window, steps - max_shift)
    errors = torch.stack(
        [(follower[steps - window :] - leader[steps - window - s : steps - s]).norm(dim=-1).mean(0) for s in range(max_shift + 1)]
    )  # (S, B)
    return errors.argmin(0), errors[0]


def stage_lags(job, data) -> dict:
    """``tool_use``'s stick tip as each stage of the chain from the ball to the real arm puts it, and each one's lag
    behind the real ball (:func:`best_shift`, the task's last steps): the ball pathway's virtual tip; its hand frame with
    its ``[θ, l]``; the self's believed hand frame with that ``[θ, l]``; the self's believed angles through the kinematics
    with it; the real tip. ``{stage: {"lag": [...], "distance": [...]}}`` per scene (steps; plant units)."""
    import dataclasses

    from models.tool_use.model import BALL, HAND, SELF, VIRTUAL
    from pcaif.hierarchy import PlanarIE
    from pcaif.hierarchy.tools import ANGLE, LENGTH, rototranslate
    from pcaif.kinematics import BodySpec

    cfg = job.cfg
    body, scale = cfg.body.spec(), cfg.body.unit_length()
    ie = PlanarIE(BodySpec([dataclasses.replace(link, length=link.length / scale) for link in body.links]))
    tool = data["mu_x/tool_intrinsic"][:, :, 0, VIRTUAL.index(BALL)]  # (T, B, 2): the ball pathway's [θ, l]

    def tip(hand):  # (T, B, 4) hand frames (model units) → the stick's far end (plant units)
        return rototranslate(tool[..., ANGLE], tool[..., LENGTH], hand)[..., :2] * scale

    frames = data["mu_x/extrinsic"][:, :, 0]  # (T, B, E, L, 4)
    stages = {
        "ball_pathway_virtual_tip": data["mu_x/tool_extrinsic"][:, :, 0, VIRTUAL.index(BALL), :2] * scale,
        "ball_pathway_hand_frame": tip(frames[:, :, BALL, HAND]),
        "self_hand_frame": tip(frames[:, :, SELF, HAND]),
        "self_angles": tip(ie.chain_from_angles(data["mu_x/intrinsic"][:, :, 0, SELF])[..., HAND, :]),
        "real_tip": data["info/stick_tip"],
    }
    out = {}
    for name, path in stages.items():
        lag, distance = best_shift(data["info/ball"], path, cfg.scene.last_steps)
        out[name] = {"lag": lag.tolist(), "distance": [round(float(d), 2) for d in distance]}
    return out


def motion_ratio(believed, real):
    """How much of a real motion a belief's first order holds: per scene ``Σ_t ⟨μ'_t, ẋ_t⟩ / Σ_t |ẋ_t|²`` (the
    least-squares factor ``c`` of ``μ' ≈ c ẋ``) over the steps given, ``believed`` and ``real`` ``(T, B, …, D)`` → ``(B,)``."""
    dims = tuple(range(2, real.dim()))
    return (believed * real).sum(dims).sum(0) / real.square().sum(dims).sum(0)


def stage_motion(job, data) -> dict:
    """``tool_use``'s beliefs' motion against the plant's over the task's last steps: :func:`motion_ratio` of each
    stage's first order (model units a unit time) against the finite difference of what it stands for (1: the belief
    holds the whole motion; below 1, the rest is carried by a prediction error, a lag), the ball pathway's angles against
    their own belief's change (a potential posture, not the real arm's); and where the stick's heading is
    split between the hand and the tool, the mean offsets (degrees) of the tool pathway's hand orientation from the real
    hand's and of the ball pathway's ``θ`` from the real stick's angle to the hand."""
    import math

    import torch

    from models.tool_use.model import BALL, HAND, SELF, TOOL, VIRTUAL
    from pcaif.hierarchy.tools import ANGLE

    cfg = job.cfg
    steps, scale = min(cfg.scene.last_steps, data["info/ball"].shape[0] - 1), cfg.body.unit_length()
    last = slice(-steps, None)

    def rate(x):  # (T, B, …) plant positions → their motion in model units a unit time, the last steps
        return (x[1:] - x[:-1])[-steps:] / (cfg.dt * scale)

    def wrap(a):
        return (a + math.pi) % (2 * math.pi) - math.pi

    angles = data["info/joint_angles"]  # (T, B, L) relative joint angles
    joints = wrap(angles[1:] - angles[:-1])[-steps:] / cfg.dt
    hand = rate(data["info/hand"])
    believed = data["mu_x/intrinsic"][:, :, 0]  # (T, B, E, L)
    own = wrap(believed[1:] - believed[:-1])[-steps:] / cfg.dt
    first = {unit: data[f"mu_x/{unit}"][:, :, 1] for unit in ("intrinsic", "extrinsic", "tool_extrinsic")}
    ratios = {
        "ball_pathway_virtual_tip": motion_ratio(
            first["tool_extrinsic"][last, :, VIRTUAL.index(BALL), :2], rate(data["info/ball"])
        ),
        "ball_pathway_hand_frame": motion_ratio(first["extrinsic"][last, :, BALL, HAND, :2], hand),
        "tool_pathway_hand_frame": motion_ratio(first["extrinsic"][last, :, TOOL, HAND, :2], hand),
        "self_hand_frame": motion_ratio(first["extrinsic"][last, :, SELF, HAND, :2], hand),
        "self_angles": motion_ratio(first["intrinsic"][last, :, SELF], joints),
        "tool_pathway_angles": motion_ratio(first["intrinsic"][last, :, TOOL], joints),
        "ball_pathway_angles": motion_ratio(first["intrinsic"][last, :, BALL], own[:, :, BALL]),
    }
    out = {name: [round(float(c), 2) for c in ratio] for name, ratio in ratios.items()}
    frames, tool = data["mu_x/extrinsic"][last, :, 0], data["mu_x/tool_intrinsic"][last, :, 0]
    real_hand = angles[last].sum(-1)  # the hand's absolute orientation (the base's is 0)
    heading = data["info/stick_heading"][last, :, 0]  # radians
    tool_hand = torch.atan2(frames[:, :, TOOL, HAND, 3], frames[:, :, TOOL, HAND, 2])

    def degrees(x):
        return [round(float(d), 2) for d in torch.rad2deg(wrap(x)).mean(0)]

    out["tool_hand_orientation_offset_deg"] = degrees(tool_hand - real_hand)
    out["ball_theta_offset_deg"] = degrees(tool[:, :, VIRTUAL.index(BALL), ANGLE] - (heading - real_hand))
    return out


def measure(task: str, seed: int, steps: int | None = None, lags: bool = False) -> dict:
    """The ten scenes from ``seed`` of ``task`` (``steps``: the task's own when ``None``): the metrics of :data:`KEYS`,
    and with ``lags`` (``tool_use``) :func:`stage_lags` and :func:`stage_motion`."""
    import torch

    torch.set_num_threads(1)
    from pcaif.runner import record_task

    job, data = record_task(task, {"seed": seed, "seeds": 10} | ({} if steps is None else {"steps": steps}))
    metrics = job.metrics(data)
    row = {"task": task, "seeds": f"{seed}-{seed + 9}", **{k: metrics[k] for k in KEYS[task]}}
    if lags and task == "tool_use":
        row["stage_lags"] = stage_lags(job, data)
        row["stage_motion"] = stage_motion(job, data)
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="*", default=list(KEYS), choices=list(KEYS))
    parser.add_argument("--steps", type=int, help="steps a run (default: the task's; a smoke test's few)")
    parser.add_argument(
        "--lags", action="store_true", help="tool_use: also each stage's lag and motion (stage_lags, stage_motion)"
    )
    parser.add_argument("--first-seeds", nargs="*", type=int, default=list(FIRST_SEEDS), help="the ten scenes from each")
    parser.add_argument("--results", default="hybrid_seeds", help="benchmarks/results/NAME.json")
    args = parser.parse_args(argv)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    rows = [measure(task, seed, args.steps, args.lags) for task in args.tasks for seed in args.first_seeds]
    write_results(args.results, rows, load=os.getloadavg())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
