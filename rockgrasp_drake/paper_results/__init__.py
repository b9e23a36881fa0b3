"""The paper's published results as CSV (transcribed from Boularias et al. 2014), printed
beside the product's own results by the experiments. Real-robot and 2014-CPU figures: compare
ratios and orderings, not absolute values."""

import csv
from pathlib import Path

_HERE = Path(__file__).resolve().parent


def read(name: str) -> list[dict[str, str]]:
    """Rows of ``<name>.csv`` (``table1_knn_vs_planner``, ``figure4_planner_regular_objects``,
    ``figure6_rock_clearing``) as dicts of strings."""
    with open(_HERE / f"{name}.csv", newline="") as f:
        return list(csv.DictReader(f))
