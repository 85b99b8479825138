"""``depth_estimation`` and the perspective projection (``fig:example_camera``).

Oracles: the projection against the pinhole written with the angle to the point, ``u = f tan(α − θ)``
with ``α = atan2(Δx, Δy)`` (one eye at a time, in Python floats), finite differences (``gradcheck``);
the fixation angles and point against their definitions (zero image, the point itself); the task against
its target (final relative depth error < 0.02 on a seeded batch of random targets); batch against
separate runs; bad configs against clear errors.
"""

from __future__ import annotations

import math

import pytest
import torch

from pcaif.config import ConfigError
from pcaif.hierarchy import PerspectiveProjection
from pcaif.plants.eyes import BinocularEyes
from pcaif.runner import resolve_config
from tests.common import EXACT, FLOAT32, GRADCHECK, assert_close, run_task

EYES = [[-40.0, 0.0], [40.0, 0.0], [5.0, -20.0]]  # two on the baseline and one off it
FOCAL = 10.0


def random_scene(batch: int = 16, seed: int = 0):
    """Gaze angles within ±40° and points 50–250 ahead within ±60 lateral (in front of every eye)."""
    gen = torch.Generator().manual_seed(seed)
    angles = torch.deg2rad(80 * torch.rand((batch, len(EYES)), generator=gen, dtype=torch.float64) - 40)
    points = torch.rand((batch, 2), generator=gen, dtype=torch.float64) * torch.tensor([120.0, 200.0]) + torch.tensor(
        [-60.0, 50.0]
    )
    return angles, points


def pinhole_by_angle(angle: float, eye: list[float], point: list[float]) -> float:
    """``u = f tan(α − θ)``: the image of a point seen at angle ``α`` from an eye gazing at ``θ``."""
    alpha = math.atan2(point[0] - eye[0], point[1] - eye[1])
    return FOCAL * math.tan(alpha - angle)


def test_projection_is_the_pinhole_of_every_eye():
    angles, points = random_scene()
    proj = PerspectiveProjection(EYES, FOCAL).double()
    image = proj(angles, points)  # (B, N), one op for every eye
    expected = torch.tensor(
        [
            [pinhole_by_angle(a, e, p) for a, e in zip(row, EYES, strict=True)]
            for row, p in zip(angles.tolist(), points.tolist(), strict=True)
        ],
        dtype=torch.float64,
    )
    assert_close(image, expected, EXACT)
    # the frames themselves: rotating back and translating gives the point
    q = proj.eye_frames(angles, points)  # (B, N, 2) = [lateral, depth]
    c, s = torch.cos(angles), torch.sin(angles)
    back = torch.stack([c * q[..., 0] + s * q[..., 1], -s * q[..., 0] + c * q[..., 1]], -1) + torch.tensor(
        EYES, dtype=torch.float64
    )
    assert_close(back, points.unsqueeze(1).expand_as(back), EXACT)


def test_one_point_per_eye_and_lateral_positions():
    angles, points = random_scene()
    proj = PerspectiveProjection(EYES, FOCAL).double()
    per_eye = points.unsqueeze(1).expand(-1, len(EYES), 2)
    assert_close(proj(angles, per_eye), proj(angles, points), EXACT)
    on_baseline = PerspectiveProjection([-40.0, 40.0], FOCAL).double()
    assert_close(on_baseline(angles[:, :2], points), proj(angles, points)[:, :2], EXACT)


def test_projection_gradients_match_finite_differences():
    angles, points = random_scene(batch=4)
    proj = PerspectiveProjection(EYES, FOCAL).double()
    assert torch.autograd.gradcheck(proj, (angles.requires_grad_(), points.requires_grad_()), **GRADCHECK)


def test_fixation_angles_and_point():
    angles, points = random_scene()
    proj = PerspectiveProjection(EYES, FOCAL).double()
    fixating = proj.fixation_angles(points)
    assert_close(proj(fixating, points), torch.zeros_like(fixating), EXACT)
    assert_close(proj.fixation_point(fixating), points, {"rtol": 1e-9, "atol": 1e-9})  # a 2×2 solve
    parallel = proj.fixation_point(torch.zeros(1, len(EYES), dtype=torch.float64))
    assert torch.isnan(parallel).all()


def test_projection_errors():
    with pytest.raises(ValueError, match="focal_length"):
        PerspectiveProjection(EYES, 0.0)
    with pytest.raises(ValueError, match="min_depth"):
        PerspectiveProjection(EYES, FOCAL, min_depth=-1.0)
    with pytest.raises(ValueError, match="eye_positions"):
        PerspectiveProjection([[0.0, 0.0, 1.0]], FOCAL)
    proj = PerspectiveProjection([-40.0, 40.0], FOCAL)
    with pytest.raises(ValueError, match="angles"):
        proj(torch.zeros(1, 3), torch.tensor([[0.0, 100.0]]))
    behind = torch.tensor([[0.0, -10.0]])
    with pytest.raises(ValueError, match="behind eye"):
        proj(torch.zeros(1, 2), behind)
    clamped = PerspectiveProjection([-40.0, 40.0], FOCAL, min_depth=5.0)(torch.zeros(1, 2), behind)
    assert_close(clamped, torch.tensor([[80.0, -80.0]]), FLOAT32)  # f · lateral / min_depth


def test_depth_estimation_infers_depth_within_two_percent():
    job, data = run_task("depth_estimation", target_coordinates="depth", steps=2000)
    m = job.metrics(data)
    assert len(m["target_depths"]) == 8 and max(m["target_depths"]) > 200  # far targets are the hard ones
    assert m["depth_error_rel"] < 0.02, m
    assert m["fixation_error_deg"] < 0.5 and m["steps_to_converge"] >= 0, m


def test_inverse_depth_coordinates_converge_sooner():
    job, data = run_task("depth_estimation")  # the default: (x, 1/depth), 400 steps
    m = job.metrics(data)
    assert m["depth_error_rel"] < 0.02 and m["fixation_error_deg"] < 0.5, m


def test_batch_equals_separate_runs():
    targets = [[30.0, 90.0], [-50.0, 200.0]]
    _, both = run_task("depth_estimation", targets=targets, batch_size=2, steps=60)
    for b, target in enumerate(targets):
        _, one = run_task("depth_estimation", targets=[target], batch_size=1, steps=60)
        assert_close(both["mu_v/eyes"][:, b], one["mu_v/eyes"][:, 0], FLOAT32)
        assert_close(both["info/joint_angles"][:, b], one["info/joint_angles"][:, 0], FLOAT32)


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"focal_length": 0.0}, "focal_length"),
        ({"focal_length": -10.0}, "focal_length"),
        ({"baseline": 0.0}, "baseline"),
        ({"targets": [[0.0, -50.0]], "batch_size": 1}, r"targets\[0\]"),
        ({"targets": [[-100.0, 10.0]], "init_deg": [60.0, 0.0], "batch_size": 1}, r"targets\[0\].*behind an eye"),
        ({"targets": [[0.0, 100.0], [0.0, 90.0]], "batch_size": 3}, "targets"),
        ({"belief_init": [0.0, 0.0]}, "belief_init"),
        ({"depth_range": [0.0, 100.0]}, "depth_range"),
        ({"target_coordinates": "polar"}, "target_coordinates"),
        ({"init_deg": [70.0, 0.0]}, "init_deg"),
    ],
)
def test_bad_config_names_the_field(overrides, field):
    with pytest.raises(ConfigError, match=field):
        resolve_config("depth_estimation", overrides)


def test_plant_refuses_a_target_behind_an_eye():
    proj = PerspectiveProjection([-40.0, 40.0], FOCAL)
    plant = BinocularEyes(proj, [[-100.0, 10.0]], [0.0, 0.0], limit_deg=60.0, dt=1.0)
    with pytest.raises(ValueError, match="behind eye 0"):
        plant.step(torch.tensor([[math.radians(60.0), 0.0]]))  # the left eye turns away from the target
