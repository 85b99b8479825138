"""Ready-made agents for the paper's tasks; importing this package registers them."""

from . import affordances, reach, track  # noqa: F401
