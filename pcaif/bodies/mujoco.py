"""A planar chain of hinge joints read from a MuJoCo model, as a :class:`~pcaif.kinematics.BodySpec`.

``mujoco`` is imported when :func:`body_from_mujoco` is called, so this module imports without it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import torch

from ..kinematics.tree import BodySpec, LinkSpec, tree_forward_kinematics

if TYPE_CHECKING:
    import mujoco

__all__ = ["MujocoBody", "body_from_mujoco"]

PLANAR_ATOL = 1e-9  #: how far (model length units, or unit-vector components) a model may be from planar


@dataclass(frozen=True)
class MujocoBody:
    """A planar chain read by :func:`body_from_mujoco`.

    Attributes:
        spec: the chain; link ``j`` goes from hinge ``j`` to hinge ``j + 1`` (the last to the tip), its
            ``init_deg`` is its angle at the model's reference pose ``qpos0`` and its ``limits_deg`` the
            joint's range (``±inf`` for an unlimited joint).
        base: ``(x, y, orientation_deg)`` of the first hinge in the root body's frame: where the chain's
            base sits and the direction of link 0 when its angle is 0.
        joint_names: the hinges, base first.
        qpos_index: each hinge's index in ``MjData.qpos``.
        offset_deg: pcaif's joint angle is ``qpos[qpos_index] + radians(offset_deg)`` (all zeros when the
            reference pose is ``qpos0 = 0`` and each link lies along its parent, as in Reacher).
    """

    spec: BodySpec
    base: tuple[float, float, float]
    joint_names: tuple[str, ...]
    qpos_index: tuple[int, ...]
    offset_deg: tuple[float, ...]

    def angles(self, qpos: torch.Tensor | np.ndarray) -> torch.Tensor:
        """pcaif's joint angles ``(..., J)`` (radians, each relative to its parent link) of MuJoCo's ``qpos (..., nq)``."""
        qpos = torch.as_tensor(qpos)
        offset = torch.deg2rad(torch.tensor(self.offset_deg, dtype=qpos.dtype, device=qpos.device))
        return qpos[..., list(self.qpos_index)] + offset

    def ends(self, angles: torch.Tensor) -> torch.Tensor:
        """End of every link ``(..., J, 2)`` in the root body's frame, for joint angles ``(..., J)``.

        :func:`~pcaif.kinematics.tree_forward_kinematics` with ``base_angle = radians(base[2])``, moved to
        ``base[:2]``.
        """
        lengths = torch.tensor(self.spec.lengths, dtype=angles.dtype, device=angles.device)
        ancestors = self.spec.ancestors.to(angles)
        _, ends = tree_forward_kinematics(angles, lengths, ancestors, math.radians(self.base[2]))
        return ends + torch.tensor(self.base[:2], dtype=angles.dtype, device=angles.device)


def body_from_mujoco(
    model: mujoco.MjModel,
    *,
    root: str | None = None,
    tip: str | None = None,
    joints: Sequence[str] | None = None,
) -> MujocoBody:
    """The planar chain of hinge joints of ``model`` whose axes are parallel to the root frame's ``z``.

    The geometry is read at the reference pose ``qpos0`` (``mujoco.mj_kinematics``): the hinges' anchors
    (``body_pos`` and ``jnt_pos`` composed along ``body_parentid``) and the tip give the links' vectors,
    whose lengths are the links' lengths. A link that is not along its parent (e.g. a child body offset
    off the body's x axis) is folded, not refused: link 0's direction is the base orientation, each
    other link's angle to its parent goes into ``offset_deg`` and ``init_deg``. Joint ranges come from
    ``jnt_range`` where ``jnt_limited`` (else ``±inf``). Non-hinge joints off the chain (Reacher's target
    slides) are skipped.

    Args:
        model: a compiled MuJoCo model.
        root: the body whose frame the chain is expressed in (default the world); it must not move with
            the chain's hinges.
        tip: the body or site (body first) at the end of the last link, e.g. Reacher's ``"fingertip"``;
            default the only child body of the last hinge's body.
        joints: the chain's hinge joints; default every hinge between ``root`` and ``tip`` (or, without
            ``tip``, every hinge below ``root``).

    Raises:
        ValueError: unknown names; a chosen joint that is not a hinge; hinges not on one serial chain; a
            joint on the chain that is not chosen (it would move the links); a non-planar model (a hinge
            axis not along ``+z``, a link with a ``z`` offset, a link of zero length); no unique tip.
    """
    import mujoco

    data = mujoco.MjData(model)
    data.qpos[:] = model.qpos0
    mujoco.mj_kinematics(model, data)
    root_id = 0 if root is None else _id(model, mujoco.mjtObj.mjOBJ_BODY, root, "root body")
    tip_body, tip_point = (None, None) if tip is None else _tip(model, data, tip)
    chosen = _chain_joints(model, root_id, tip_body, joints)
    to_root = _frame(data, root_id)
    names = [_name(model, mujoco.mjtObj.mjOBJ_JOINT, j, "joint") for j in chosen]
    for j, name in zip(chosen, names, strict=True):
        axis = to_root(data.xanchor[j] + data.xaxis[j]) - to_root(data.xanchor[j])
        if np.abs(axis[:2]).max() > PLANAR_ATOL or axis[2] < 0:
            raise ValueError(
                f"body_from_mujoco: joint '{name}' has axis {axis.round(6).tolist()} in the root frame; a planar chain needs +z"
            )
    if tip_body is None:
        tip_body, tip_point = _only_child(model, data, int(model.jnt_bodyid[chosen[-1]]))
    _check_path(model, root_id, tip_body, chosen)
    points = np.stack([to_root(data.xanchor[j]) for j in chosen] + [to_root(tip_point)])  # (J + 1, 3)
    links = _links(points[1:] - points[:-1], names)  # (J,) lengths and absolute directions
    return _body(model, chosen, names, points[0], *links)


def _links(vectors: np.ndarray, names: list[str]) -> tuple[list[float], list[float]]:
    """Lengths and directions (radians) of the ``(J, 3)`` link vectors, checked planar and non-degenerate."""
    for vector, name in zip(vectors, names, strict=True):
        if abs(vector[2]) > PLANAR_ATOL:
            raise ValueError(f"body_from_mujoco: the link of joint '{name}' leaves the plane: offset {vector.round(6).tolist()}")
        if np.hypot(vector[0], vector[1]) <= PLANAR_ATOL:
            raise ValueError(
                f"body_from_mujoco: the link of joint '{name}' has zero length (the next joint or tip is on its axis)"
            )
    return np.hypot(vectors[:, 0], vectors[:, 1]).tolist(), np.arctan2(vectors[:, 1], vectors[:, 0]).tolist()


def _body(
    model, chosen: list[int], names: list[str], base: np.ndarray, lengths: list[float], directions: list[float]
) -> MujocoBody:
    """The :class:`MujocoBody` of the chosen hinges, given the links' lengths and absolute directions at ``qpos0``."""
    import mujoco

    relative = [0.0] + [math.remainder(b - a, 2 * math.pi) for a, b in zip(directions, directions[1:], strict=False)]
    qpos_index = [int(model.jnt_qposadr[j]) for j in chosen]
    offsets = [rel - float(model.qpos0[q]) for rel, q in zip(relative, qpos_index, strict=True)]  # angle = qpos + offset
    specs = []
    for k, j in enumerate(chosen):
        limits = model.jnt_range[j] + offsets[k] if model.jnt_limited[j] else np.array([-math.inf, math.inf])
        body = _name(model, mujoco.mjtObj.mjOBJ_BODY, int(model.jnt_bodyid[j]), "body")
        specs.append(LinkSpec(body, k - 1, lengths[k], math.degrees(relative[k]), np.degrees(limits).tolist()))
    base_pose = (float(base[0]), float(base[1]), math.degrees(directions[0]))
    return MujocoBody(BodySpec(specs), base_pose, tuple(names), tuple(qpos_index), tuple(math.degrees(o) for o in offsets))


def _chain_joints(model, root_id: int, tip_body: int | None, joints: Sequence[str] | None) -> list[int]:
    """The chosen hinge joints' ids, base first, checked to be hinges on one serial chain."""
    import mujoco

    hinge = mujoco.mjtJoint.mjJNT_HINGE
    if joints is not None:
        chosen = [_id(model, mujoco.mjtObj.mjOBJ_JOINT, name, "joint") for name in joints]
        for j, name in zip(chosen, joints, strict=True):
            if model.jnt_type[j] != hinge:
                kind = mujoco.mjtJoint(model.jnt_type[j]).name.removeprefix("mjJNT_").lower()
                raise ValueError(f"body_from_mujoco: joint '{name}' is a {kind} joint, not a hinge")
    else:
        below = _path(model, root_id, tip_body) if tip_body is not None else None
        chosen = [
            j
            for j in range(model.njnt)
            if model.jnt_type[j] == hinge
            and (_is_below(model, int(model.jnt_bodyid[j]), root_id) if below is None else model.jnt_bodyid[j] in below)
        ]
    if not chosen:
        raise ValueError("body_from_mujoco: no hinge joint between the root and the tip")
    chosen.sort(key=lambda j: (_depth(model, int(model.jnt_bodyid[j])), j))
    for a, b in zip(chosen, chosen[1:], strict=False):
        body_a, body_b = int(model.jnt_bodyid[a]), int(model.jnt_bodyid[b])
        if body_a == body_b or not _is_below(model, body_b, body_a):
            names = [_name(model, mujoco.mjtObj.mjOBJ_JOINT, j, "joint") for j in (a, b)]
            raise ValueError(f"body_from_mujoco: joints {names} are not one after the other on a serial chain")
    return chosen


def _check_path(model, root_id: int, tip_body: int, chosen: list[int]) -> None:
    """``ValueError`` unless the tip hangs below the last hinge and every joint from the root to the tip is chosen."""
    import mujoco

    last_body = int(model.jnt_bodyid[chosen[-1]])
    if tip_body != last_body and not _is_below(model, tip_body, last_body):
        raise ValueError("body_from_mujoco: the tip is not on the chain below the last hinge")
    path = _path(model, root_id, tip_body)
    for j in range(model.njnt):
        if model.jnt_bodyid[j] in path and j not in chosen:
            name = _name(model, mujoco.mjtObj.mjOBJ_JOINT, j, "joint")
            raise ValueError(f"body_from_mujoco: joint '{name}' lies between the root and the tip but is not in the chain")


def _path(model, root_id: int, body: int) -> set[int]:
    """Bodies from ``body`` up to ``root_id`` (``root_id`` itself excluded)."""
    path = set()
    while body != root_id:
        if body == 0:
            raise ValueError("body_from_mujoco: the tip does not hang below the root body")
        path.add(body)
        body = int(model.body_parentid[body])
    return path


def _is_below(model, body: int, ancestor: int) -> bool:
    """Whether ``body`` is a strict descendant of ``ancestor``."""
    while body != 0:
        body = int(model.body_parentid[body])
        if body == ancestor:
            return True
    return False


def _depth(model, body: int) -> int:
    depth = 0
    while body != 0:
        body, depth = int(model.body_parentid[body]), depth + 1
    return depth


def _tip(model, data, tip: str) -> tuple[int, np.ndarray]:
    """The tip's body and world position at ``qpos0``: a body of that name, else a site."""
    import mujoco

    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, tip)
    if body >= 0:
        return body, data.xpos[body].copy()
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, tip)
    if site >= 0:
        return int(model.site_bodyid[site]), data.site_xpos[site].copy()
    raise ValueError(f"body_from_mujoco: tip '{tip}' is neither a body nor a site of the model")


def _only_child(model, data, body: int) -> tuple[int, np.ndarray]:
    """The only child body of ``body`` and its world position, used as the tip when none is named."""
    children = [b for b in range(model.nbody) if b != 0 and model.body_parentid[b] == body]
    if len(children) != 1:
        raise ValueError(
            f"body_from_mujoco: the last hinge's body has {len(children)} child bodies; name the tip (a body or site)"
        )
    return children[0], data.xpos[children[0]].copy()


def _frame(data, body: int):
    """The map from world coordinates to ``body``'s frame at the current pose."""
    rotation, origin = data.xmat[body].reshape(3, 3).copy(), data.xpos[body].copy()
    return lambda point: rotation.T @ (np.asarray(point) - origin)


def _id(model, kind, name: str, what: str) -> int:
    import mujoco

    index = mujoco.mj_name2id(model, kind, name)
    if index < 0:
        raise ValueError(f"body_from_mujoco: unknown {what} '{name}'")
    return index


def _name(model, kind, index: int, what: str) -> str:
    import mujoco

    return mujoco.mj_id2name(model, kind, index) or f"{what}{index}"
