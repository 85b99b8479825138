import sys
from pathlib import Path

# the repository root (models/, train/) is importable even without an install
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import pytest  # noqa: E402

from pcaif.runner import default_dtype  # noqa: E402


@pytest.fixture
def float64_default():
    """Module constants (precisions, lengths, targets, jacobians) are built in the default dtype: float64 here.

    Use with ``pytestmark = pytest.mark.usefixtures("float64_default")`` in files whose oracles are float64.
    """
    with default_dtype("float64"):
        yield
