"""Learning the grasp quality [paper, *Learning the grasp quality*]: k-NN regression on collision
surfaces and the example dataset it learns from. Pure numerics: no Drake systems.
"""

from rockgrasp_drake.numerics.learning.dataset import (
    SCHEMA_VERSION,
    Dataset,
    load_dataset,
    save_dataset,
)
from rockgrasp_drake.numerics.learning.knn import KnnRegressor, k_smallest

__all__ = [
    "SCHEMA_VERSION",
    "Dataset",
    "KnnRegressor",
    "k_smallest",
    "load_dataset",
    "save_dataset",
]
