"""Where a checkout keeps its models, scenarios and logs."""

from pathlib import Path

#: Repository root when run from a checkout (models/ and diagrams/ live there).
REPO_ROOT = Path(__file__).resolve().parent.parent.parent
MODELS_DIR = REPO_ROOT / "models"
DIAGRAMS_DIR = REPO_ROOT / "diagrams"
LOGS_DIR = REPO_ROOT / "logs"
