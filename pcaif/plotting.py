"""Figures: panels of the paper's plots and the scenes of the GIFs (arms, beliefs, targets, obstacles).

Tasks call these from their ``plot`` and ``scene`` methods; nothing here runs inside a simulation step.
matplotlib is imported lazily, with the non-interactive ``Agg`` backend.
"""

from __future__ import annotations

from pathlib import Path

import torch

from .bodies.ie_arm import OBSTACLE_RADIUS, IEArmSettings

__all__ = ["ie_arm_scene", "save_figure", "subplots"]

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
