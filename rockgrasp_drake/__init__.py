"""rockgrasp-drake: autonomous clearing of rock piles in Drake.

A reproduction and extension of Boularias, Bagnell and Stentz, "Efficient Optimization for
Autonomous Robotic Manipulation of Natural Objects" (AAAI 2014).
"""

from pathlib import Path

__version__ = "0.1.0"

#: Repository root when run from a checkout (models/ and diagrams/ live there).
REPO_ROOT = Path(__file__).resolve().parent.parent
MODELS_DIR = REPO_ROOT / "models"
DIAGRAMS_DIR = REPO_ROOT / "diagrams"
LOGS_DIR = REPO_ROOT / "logs"
