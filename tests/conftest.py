import sys
from pathlib import Path

# the repository root (models/, train/) is importable even without an install
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
