"""Figures: panels of the paper's plots and the scenes of the GIFs (arms, beliefs, targets, obstacles).

Tasks call these from their ``plot`` and ``scene`` methods; nothing here runs inside a simulation step.
matplotlib is imported lazily, with the non-interactive ``Agg`` backend.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import torch

from .bodies.ie_arm import OBSTACLE_RADIUS, IEArmSettings
from .kinematics import planar_forward_kinematics

__all__ = ["Curve", "Panel", "ie_arm_scene", "joint_arm_scene", "panel_figure", "save_figure", "subplots"]

BELIEF_COLOURS = ("tab:cyan", "tab:red", "tab:gray")  #: believed arms of the self, then of each object entity

DPI = 110  #: resolution of the PNG files


def subplots(rows: int, figsize=(7, 7)):
    """``rows`` panels sharing the x axis (a new figure)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(rows, 1, figsize=figsize, sharex=True)


def save_figure(fig, out_dir: Path, name: str) -> Path:
    """Write ``fig`` to ``out_dir / name`` and close it."""
    import matplotlib.pyplot as plt

    path = out_dir / name
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def ie_arm_scene(arm: IEArmSettings, data: dict, t: int) -> dict:
    """Real body (segments by parent), believed body, targets and obstacles at step ``t`` of batch element 0."""
    parents = torch.tensor(arm.body.spec().parents) + 1
    joints = data["info/joints"][t, 0]
    belief = torch.cat([torch.zeros(1, 2), data["mu_x/extrinsic"][t, 0, 0, 0, :, :2] * arm.body.unit_length()])
    arms = [(torch.stack([joints[p], joints[j + 1]]), {"color": "tab:blue", "lw": 2}) for j, p in enumerate(parents.tolist())]
    arms += [
        (torch.stack([belief[p], belief[j + 1]]), {"color": "tab:cyan", "linestyle": "--", "lw": 0.8})
        for j, p in enumerate(parents.tolist())
    ]
    objects = [(data[f"info/{o['name']}"][t, 0], "ball", 10.0, "tab:red") for o in arm.targets]
    objects += [(data[f"info/{o['name']}"][t, 0], "square", o.get("radius", OBSTACLE_RADIUS), "tab:green") for o in arm.obstacles]
    return {"arms": arms, "objects": objects, "text": f"t={t}"}


@dataclass
class Curve:
    """One line of a panel: ``values (T,)`` against the step, or against ``x`` when given."""

    label: str
    values: torch.Tensor
    style: str = "-"
    x: Sequence | None = None
    options: dict = field(default_factory=dict)  #: more matplotlib keyword arguments (``lw``, ``ms``, ``color``)


@dataclass
class Panel:
    """One panel of a figure: its curves, its y label, horizontal and vertical reference lines."""

    ylabel: str
    curves: list[Curve]
    hlines: list[float] = field(default_factory=list)
    vlines: list[tuple[float, str]] = field(default_factory=list)  #: ``(step, label)``
    log: bool = False


def panel_figure(out_dir: Path, name: str, panels: list[Panel], figsize=(7, 7)) -> Path:
    """The panels stacked over a shared step axis, written to ``out_dir / name``."""
    fig, axes = subplots(len(panels), figsize=figsize)
    axes = [axes] if len(panels) == 1 else list(axes)
    for ax, panel in zip(axes, panels, strict=True):
        for curve in panel.curves:
            values = curve.values.detach().cpu()
            args = (values,) if curve.x is None else (curve.x, values)
            ax.plot(*args, curve.style, label=curve.label, **curve.options)
        for y in panel.hlines:
            ax.axhline(y, color="k", lw=0.6, ls=":")
        for x, label in panel.vlines:
            ax.axvline(x, color="tab:gray", lw=0.6, ls="--", label=label)
        ax.set_ylabel(panel.ylabel)
        if panel.log:
            ax.set_yscale("log")
        if any(c.label for c in panel.curves):
            ax.legend(loc="best", fontsize=7)
    axes[-1].set_xlabel("step")
    return save_figure(fig, out_dir, name)


def joint_arm_scene(
    data: dict, t: int, lengths: Sequence[float], unit: str = "arm", entities: int = 1, objects=(), text: str = ""
) -> dict:
    """A joint-angle arm at step ``t`` of batch element 0: the real arm, and the arm that each of the first
    ``entities`` entities of ``unit``'s belief ``(T, B, K, E, J)`` would put there (self first, dashed)."""
    lengths = torch.as_tensor(lengths, dtype=data["info/joints"].dtype)
    mu = data[f"mu_x/{unit}"][t, 0, 0]  # (E, J) or (J,)
    mu = mu.unsqueeze(0) if mu.dim() == 1 else mu
    arms = [(data["info/joints"][t, 0], {"color": "tab:blue", "lw": 2})]
    for e in range(entities):
        arms.append((planar_forward_kinematics(mu[e], lengths), {"color": BELIEF_COLOURS[e], "linestyle": "--", "lw": 0.8}))
    return {"arms": arms, "objects": list(objects), "text": text or f"t={t}"}
