"""Sinks chosen by the runner: TensorBoard scalars, plots, GIFs. Heavy imports happen lazily."""

from .animation import draw_scene, save_gif
from .tensorboard import TensorBoardLogger

__all__ = ["TensorBoardLogger", "draw_scene", "save_gif"]
