"""Ready-made agents for the paper's tasks; each registers through the ``pcaif.tasks`` entry points (``pyproject.toml``)."""
