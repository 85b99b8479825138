"""Drawing of arms and objects, and the optional GIF of a run (matplotlib, Pillow writer)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["draw_scene", "save_gif"]


def draw_scene(ax, scene: dict[str, Any], extent: float) -> None:
    """Draw ``{"arms": [(joints (J+1, 2), style)], "objects": [(xy, shape, size, colour)], "text": str}``."""
    from matplotlib.patches import Circle, Rectangle

    ax.clear()
    ax.set_xlim(-extent, extent)
    ax.set_ylim(-extent, extent)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    for joints, style in scene.get("arms", []):
        ax.plot(joints[:, 0], joints[:, 1], **{"marker": "o", "markersize": 3, "linestyle": "-", **style})
    for xy, shape, size, colour in scene.get("objects", []):
        if shape == "square":
            ax.add_patch(Rectangle((xy[0] - size, xy[1] - size), 2 * size, 2 * size, color=colour, alpha=0.7))
        else:
            ax.add_patch(Circle((xy[0], xy[1]), size, color=colour, alpha=0.7))
    if "text" in scene:
        ax.text(0.02, 0.02, scene["text"], transform=ax.transAxes)


def save_gif(frames: list[dict[str, Any]], path: Path, extent: float, fps: int = 20) -> Path:
    """Render a list of scenes to ``path`` as a GIF."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    fig, ax = plt.subplots(figsize=(4, 4))
    anim = FuncAnimation(fig, lambda i: draw_scene(ax, frames[i], extent), frames=len(frames))
    anim.save(str(path), writer=PillowWriter(fps=fps))
    plt.close(fig)
    return path
